"""Check 4's numerics clause: a term's early effect that its own hook interval makes (issue 16, session 20).

The diagnosis model applies a candidate's hooks once per output interval (``sim.output_dt``, 0.5 ms):
the term reads the state at the start of the interval (a strut's stroke rate by backward difference,
candidates.StrutFriction) and its force is held over it (simchannels.DiagnosisStepper). Where the
state barely moves this is not a converged discretisation of the term's law. Measured (lib20,
library seed 49 rec_006: a one-leg Stribeck friction on leg 1, touching 52 ms after first contact,
its crush from ~106 ms): before the crush, the strut sits at a stroke of 0.02-0.04 mm, and a
friction F_c tanh(v / v_e) + c_v v computed from the last interval's rate and held for the next one
ratchets the plastic crush (Eq. 1's D_max only grows) forward by

    hook interval   0.5 ms        0.25 ms       0.125 ms      (physics step 5e-5 / 2.5e-5 / 1.25e-5 s
    truth's law     0.27-0.31 mm  0.08-0.10 mm  0.01-0.03 mm   changes it by < 0.06 mm)
    library fit     0.14-0.18 mm  0.01-0.03 mm  -0.01 mm

(`/work/scratch/lib20/num_probe2.py`, docs/diagnose.md "Library misses, session 20"): the early
effect vanishes as the interval is refined, so it is the model's numerics, not the term's physics.
Check 4 (timeholdout.py) judged that artefact against the noise alone: the truth's own law, simulated
in the diagnosis model, failed it (leg 1's strokes +1379 before the onset against 108 allowed).

The clause: a group check 4 finds worse is simulated again, term and nominal alike, with the hook
interval divided by ``REFINE`` (physics steps at most the new interval; the nominal's step correction
interpolated onto the finer grid and added to both, as to every prediction), and it stays worse only
when the term's pre-onset rise over the nominal there still exceeds the same allowance 5 sqrt(2 n),
both as fitted and with the touchdown conditions re-estimated (timeholdout.judge on the refined pair).
So the clause can only lift a refusal, and only where the rise is a numerical artefact of the hook
interval: a term that acts before the effect starts because its physics is wrong there (a from-
touchdown term for a late effect) moves the prediction there at every interval and is still refused.
Called by acceptance.acceptance right after check 4 (:func:`rejudge_holdout`). Terms without hooks held over an interval are not re-judged: an exact config form (configfit.py) and a
sensor-only term (plugins.is_sensor_only) act on no interval. Cost: one batch of two samples at half
the output interval, only where check 4 fails (0.9-1.5 CPU s measured on seed 49 rec_006; docs/diagnose.md
"Library misses, session 20").
"""
from __future__ import annotations

from typing import Any

import numpy as np

#: The clause on (False: check 4 as before session 20; for checks).
ENABLED = True
#: The hook interval of the re-judgement is the diagnosis' output interval divided by this.
REFINE = 2


def applies(d: Any, name: str) -> bool:
    """True when the term ``name`` acts through hooks held over the output interval (not an exact
    config form, not a sensor-only term)."""
    from mars_lander_sim.core.extensions.plugins import is_sensor_only

    if name in getattr(d, "config_form_", set()):
        return False
    return not is_sensor_only(d.library_[name])


def refined_config(d: Any) -> Any:
    """The diagnosis' run config (``d.cfg_run_``) with the output interval (s) divided by REFINE and
    every physics step at most that interval."""
    from mars_lander_sim.diagnose.simchannels import rig_config

    cfg = d.cfg_run_
    out = float(cfg.sim.output_dt) / REFINE
    dt_imp = float(getattr(cfg.sim, "dt_impact", cfg.sim.dt))
    k = max(1, int(round(out / dt_imp)))
    dt_imp = out / k  # a whole number of steps per interval
    k2 = max(1, int(np.ceil(out / float(cfg.sim.dt) - 1e-9)))
    return rig_config(cfg, d.recording_.setup, dt_imp, out, float(cfg.sim.t_end), out / k2)


def refined_z(d: Any, name: str, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(nominal z, term z) of the residual vector (zvector.zvec: the fits' noise-and-model floor),
    both simulated at :func:`refined_config` in one batch (the term at ``theta``, the nominal as the
    term at its nulls), each with the diagnosis' step correction interpolated onto the finer grid."""
    from mars_lander_sim.diagnose.simchannels import predicted_signals, run_terms

    cls = d.library_[name]
    rows = np.vstack([np.asarray(theta, dtype=float), [p.null for p in cls.params]])
    run = run_terms(refined_config(d), d.cond_, d.plane_, [(cls, rows)], 2, chunk=0, parallel=False)
    corr = getattr(d, "correction_", None) or {}
    grid = getattr(d, "sigma_model_grid_", {})
    out = []
    for k in (1, 0):
        pred = predicted_signals(run, k, d.recording_.profile, d.plane_, d.pre_s_)
        fixed = {}
        for n, (t, v) in pred.items():
            tc = grid[n][0] if n in grid else None  # the coarse output grid the correction is on
            if n in corr and tc is not None and corr[n].shape[0] == len(tc):
                c = corr[n].reshape(len(tc), -1)
                v = v + np.column_stack([np.interp(t, tc, c[:, j]) for j in range(c.shape[1])]).reshape(v.shape)
            fixed[n] = (t, v)
        out.append(d._zvec(fixed))
    return out[0], out[1]


def rejudge(d: Any, name: str, theta: np.ndarray, t: np.ndarray, groups: list[str], t_on: float,
            worse: list[dict[str, Any]]) -> dict[str, Any]:
    """The clause of the module docstring for the groups ``worse`` check 4 found (timeholdout.judge's
    rows; ``t`` each residual element's time, ``groups`` its group, ``t_on`` the split, s): returns
    ``still_worse`` (the groups that stay worse at the refined interval), ``groups`` (their refined
    rows) and ``output_dt_s`` (the refined hook interval)."""
    from mars_lander_sim.diagnose.timeholdout import judge

    z0, zt = refined_z(d, name, theta)
    rows, bad = judge(z0, zt, d._zbasis(), t, groups, t_on)
    names = {w["group"] for w in worse}
    still = [r["group"] for r in bad if r["group"] in names]
    return {"output_dt_s": float(d.cfg_run_.sim.output_dt) / REFINE, "still_worse": still,
            "groups": [r for r in rows if r["group"] in names]}


def rejudge_holdout(d: Any, out: dict[str, Any], name: str, theta: np.ndarray) -> None:
    """Apply the clause to check 4's result ``out`` (timeholdout.before_onset's dict) in place: when it
    found groups worse and the clause applies (``ENABLED``, :func:`applies`), ``out["refined"]`` gets
    :func:`rejudge`'s result, ``out["worse"]`` keeps only the groups still worse and ``out["ok"]`` follows."""
    from mars_lander_sim.diagnose import zvector
    from mars_lander_sim.diagnose.timeholdout import group_names

    if not out.get("worse") or not ENABLED or not applies(d, name):
        return
    out["refined"] = rf = rejudge(d, name, theta, zvector.ztimes(d), group_names(d), float(out["t_split_s"]),
                                  out["worse"])
    out["worse"] = [w for w in out["worse"] if w["group"] in rf["still_worse"]]
    out["ok"] = not out["worse"]

"""The order of the fine step's schemes (sim.fine_scheme) against a converged reference
(docs/performance.md, "The fine kick, session 9").

    python scripts/fine_kick_order.py drop [--schemes euler,sdirk2] [--extra JSON]
    python scripts/fine_kick_order.py sample 245 --on [--schemes euler,sdirk2]

drop: the table4-1 drop (flat plane, thrusters off, 1.5 s); sample: one default-campaign sample
with test_equal_physics's pins (REF_LANDER, terrain paper-lunar), 10 s. Every step of the fine
phase on sim.dt_impact = 5e-5, 1e-4, 2e-4, 4e-4 s for each scheme, against euler at 5e-5 / 16 s;
sim.output_dt 2 ms for every run (4e-4 s must divide it; --output-dt 1.6e-3 for 8e-4 s), so the sampled
observables are those of 2 ms outputs. Prints per scheme and step the error of each observable (drop: the largest strut
crush D_S mm, the lowest body height mm, the largest sampled body acceleration m/s^2, and over
all outputs the largest body-position and strut-crush deviation, mm; sample: test_equal_physics's
six observations) and the observed order log2(e(2 dt) / e(dt)) of the trajectory deviations.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

DTS = (5e-5, 1e-4, 2e-4, 4e-4)
OUT: dict[str, float] = {"sim.output_dt": 2e-3}
PAR: dict[str, float] = {}  # kernel slots set after the config (--par, diagnosis only)


def drop(updates: dict[str, Any]) -> dict[str, np.ndarray]:
    """The table4-1 drop's observables (see the module docstring) for config updates."""
    from mars_lander_sim.core.conditions import case
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.core.model.params import SLOT
    from mars_lander_sim.core.stepper import Stepper
    from mars_lander_terrain.surface import PlaneSurface

    cond, ov = case("table4-1")
    cfg = load_lander_config().with_updates(**ov, **OUT, **updates)
    st = Stepper(cfg, cond, PlaneSurface(np.deg2rad(cond.alpha_s_deg), np.deg2rad(cond.beta_s_deg)),
                 thrusters_on=False, t_end=1.5)
    for name, val in PAR.items():
        st.par[SLOT[name]] = val
    while not st.done:
        st.advance(np.zeros((1, 10)))
    tr = st.trajectory()
    ke0 = 0.5 * st.geo.m_total * (cond.v_x ** 2 + cond.v_h ** 2)
    return {"stroke": np.array(st.dmax.max() * 1e3), "zmin": np.array(tr.pos[0, :, 2].min() * 1e3),
            "amax": np.array(np.linalg.norm(tr.accel[0], axis=-1).max()), "z": tr.pos[0, :, 2] * 1e3, "xy": tr.pos[0, :, :2] * 1e3,
            "strk": tr.stroke[0].reshape(len(tr.pos[0]), -1) * 1e3,
            "ledger": np.array(st.energy_ledger()["residual"][0] / ke0), "steps": st.n_steps[0].copy()}


def sample(updates: dict[str, Any], k: int, on: bool) -> dict[str, np.ndarray]:
    """test_equal_physics's six observations of campaign sample k (mm, mm, deg, mm, m/s^2, deg)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
    import test_equal_physics as EP

    obs, fail = EP.campaign_observations([k], on, {**OUT, **updates})
    sc = np.array([1e3, 1e3, math.degrees(1.0), 1e3, 1.0, math.degrees(1.0)])
    return {name: np.array(obs[0, j] * sc[j]) for j, name in enumerate(("l_min", "h_min", "alpha_e", "d_s", "a_max",
                                                                         "psi"))} | {"fail": np.array(str(fail[0]))}


def err(a: np.ndarray, b: np.ndarray) -> float:
    """The largest absolute difference (trajectories: over all outputs and components)."""
    n = min(a.shape[0], b.shape[0]) if a.ndim else 0
    return float(np.max(np.abs(a[:n] - b[:n]))) if a.ndim else float(abs(a - b))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case", choices=("drop", "sample"))
    ap.add_argument("k", nargs="?", type=int, default=245, help="campaign sample (case sample)")
    ap.add_argument("--on", action="store_true", help="thrusters-on arm (case sample)")
    ap.add_argument("--schemes", default="euler,sdirk2")
    ap.add_argument("--extra", default="{}", help="JSON config updates for every run but the reference")
    ap.add_argument("--par", default="{}", help="JSON kernel slots for every run but the reference (drop)")
    ap.add_argument("--check-ref", action="store_true", help="also euler at dt/8 against the reference")
    ap.add_argument("--dts", default=",".join(str(d) for d in DTS))
    ap.add_argument("--ref", default="", help="an .npz file: the reference is loaded from it if it exists, else "
                    "computed and saved there (the same case, sample, arm, first step and output step)")
    ap.add_argument("--output-dt", type=float, default=2e-3, help="s, sim.output_dt of every run (sim.dt half of "
                    "it, sim.control_period 5x it; 1.6e-3 lets 8e-4 s divide it)")
    a = ap.parse_args()
    OUT.update({"sim.output_dt": a.output_dt, "sim.dt": a.output_dt / 2, "sim.control_period": 5 * a.output_dt})
    from mars_lander_sim.common.errors import PhysicsError
    extra = json.loads(a.extra)
    par = json.loads(a.par)
    run = (lambda u: drop(u)) if a.case == "drop" else (lambda u: sample(u, a.k, a.on))
    t = time.process_time()
    dts = [float(x) for x in a.dts.split(",")]
    if a.ref and Path(a.ref).exists():
        ref = dict(np.load(a.ref))
    else:
        ref = run({"sim.dt_impact": dts[0] / 16, "sim.fine_scheme": "euler"})
        if a.ref:
            np.savez(a.ref, **ref)  # type: ignore[arg-type]
    print(f"reference: euler at {dts[0] / 16:.4g} s ({time.process_time() - t:.0f} CPU s): "
          + ", ".join(f"{k} {float(v):.4f}" for k, v in ref.items() if v.ndim == 0 and v.dtype.kind == "f"))
    if a.check_ref:  # the reference's own error: euler at twice its step against it
        o = run({"sim.dt_impact": dts[0] / 8, "sim.fine_scheme": "euler"})
        print(f"euler at {dts[0] / 8:.4g} s against it: "
              + ", ".join(f"{k} {err(o[k], ref[k]):.4g}" for k in ref if k not in ("steps", "ledger", "fail")))
    for sch in a.schemes.split(","):
        prev: dict[str, float] = {}
        for dt in dts:
            PAR.update(par)
            try:
                o = run({"sim.dt_impact": dt, "sim.fine_scheme": sch, **extra})
            except PhysicsError as exc:
                print(f"{sch:7s} {dt:.2g}: diverged ({exc})")
                prev = {}
                continue
            finally:
                PAR.clear()
            e = {k: err(o[k], ref[k]) for k in ref if k not in ("steps", "ledger", "fail")}
            order = "  ".join(f"p({k}) {math.log2(e[k] / prev[k]):.2f}" for k in ("z", "strk", "d_s", "l_min")
                              if k in e and k in prev and e[k] > 0)
            extra_s = f" ledger {float(o['ledger']):+.2e} KE0" if "ledger" in o else ""
            print(f"{sch:7s} {dt:.2g}: " + ", ".join(f"{k} {v:.4g}" for k, v in e.items()) + extra_s
                  + (f"  [{order}]" if order else "") + (f" fail {o['fail']}" if "fail" in o else ""))
            prev = {k: e[k] for k in e}


if __name__ == "__main__":
    main()

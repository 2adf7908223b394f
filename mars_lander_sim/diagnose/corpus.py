"""Concealed-effect corpus: 'real' drop-rig recordings from a truth model, and a separate key.

Recording k (seed split per recording with ``numpy.random.SeedSequence.spawn``, so recording k
is the same whatever n is) gets:

* an effect kind by a fixed rotation over [clean, truth effects...], its parameters drawn by the
  effect (near what the channels detect), touchdown conditions drawn around the paper's Table 4
  drop cases, and planned conditions (the log sheet) that differ from the true ones by the rig's
  dispersion;
* a truth simulation at ``dt_truth`` (finer than the diagnosis' step) with the effect;
* per-channel noise and bias of the profile, a recording clock offset, its own sample phase.

The bag holds the same topics, types, frame ids and setup fields whatever the effect (no trace of
the answer); the key (``key.yaml``) sits next to the ``bags/`` directory, never inside a bag.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.core.extensions.plugins import Term
from mars_lander_sim.diagnose.profiles import DROP_RIG, RecordingProfile
from mars_lander_sim.diagnose.recording import ChannelData, Recording, write_bag
from mars_lander_sim.diagnose.simchannels import raw_channels, resample_raw, rig_config, run_terms
from mars_lander_sim.diagnose.truth import BUILTIN_TRUTH, TruthEffect
from mars_lander_sim.common.errors import DiagnoseError

#: Numerics of the truth: a finer physics step than the diagnosis (5e-5 s, and its 2.5e-5 s check).
DT_TRUTH = 1.25e-5
OUT_DT_TRUTH = 2.5e-4
SIM_SPAN = 1.0  # s simulated after the simulator's start (touchdown ~ 7 ms after it)
ENVIRONMENT = {"gravity": 9.81, "engine": False}


@dataclass
class CorpusItem:
    """One recording to make: kind (truth effect class or None), parameters, true and planned conditions."""

    index: int
    effect: type[TruthEffect] | None
    theta: np.ndarray
    true: dict[str, float]
    planned: dict[str, float]
    rng: np.random.Generator


def _draw_conditions(rng: np.random.Generator) -> tuple[dict[str, float], dict[str, float]]:
    """True conditions around Table 4 (case 1 level or case 2 8-deg slope) and the log sheet's."""
    slope = float(rng.choice([0.0, 8.0]))
    true = {"alpha_s_deg": slope, "beta_s_deg": float(rng.uniform(0, 360)) if slope else 0.0,
            "v_h": float(rng.uniform(0.6, 1.4)), "beta_v_deg": float(rng.uniform(0, 360)),
            "v_x": float(rng.uniform(2.7, 3.2)), "theta_x_deg": float(45.0 + rng.normal(0, 2.0)),
            "theta_y_deg": float(rng.normal(0, 0.4)), "theta_z_deg": float(rng.normal(0, 0.4)),
            "omega_x_dps": float(rng.normal(0, 0.3)), "omega_y_dps": float(rng.normal(0, 0.3)),
            "omega_z_dps": float(rng.normal(0, 0.3))}
    return true, planned_from(true, rng)


def planned_from(true: dict[str, float], rng: np.random.Generator) -> dict[str, float]:
    """The log sheet of a touchdown: the rig's dispersion on speeds and attitude, rates 0."""
    planned = dict(true)
    planned["v_x"] = round(true["v_x"] * (1 + rng.normal(0, 0.02)), 2)
    planned["v_h"] = round(true["v_h"] * (1 + rng.normal(0, 0.03)), 2)
    for k in ("theta_x_deg", "theta_y_deg", "theta_z_deg"):
        planned[k] = round(true[k] + rng.normal(0, 0.3), 2)
    for k in ("omega_x_dps", "omega_y_dps", "omega_z_dps"):
        planned[k] = 0.0
    return planned


def plan(n: int, seed: int, effects: list[type[Term]] | None = None) -> list[CorpusItem]:
    """The n recordings of a corpus (kinds rotate over [clean, *effects])."""
    if n < 1:
        raise DiagnoseError(f"a corpus needs n >= 1 recordings, got {n}")
    kinds: list[type[Term] | None] = [None, *(effects or list(BUILTIN_TRUTH))]
    items = []
    for k, ss in enumerate(np.random.SeedSequence(seed).spawn(n)):
        rng = np.random.default_rng(ss)
        eff = kinds[k % len(kinds)]
        true, planned = _draw_conditions(rng)
        theta = np.zeros(0) if eff is None else np.asarray(
            eff.draw(rng) if hasattr(eff, "draw") else [rng.uniform(p.lo, p.hi) for p in eff.params], dtype=float)
        items.append(CorpusItem(index=k, effect=eff, theta=theta, true=true, planned=planned, rng=rng))  # type: ignore[arg-type]
    return items


def setup_dict(cfg: Any, planned: dict[str, float], profile: RecordingProfile) -> dict[str, Any]:
    """The setup message: the same fields for every recording of the profile."""
    return {"profile": profile.name, "format_version": 1,
            "lander": {"main_body_kg": float(cfg.mass.main_body), "footpad_spacing_m": float(cfg.geometry.footpad_spacing)},
            "terrain": {"alpha_s_deg": planned["alpha_s_deg"], "beta_s_deg": planned["beta_s_deg"]},
            "environment": dict(ENVIRONMENT),
            "planned_conditions": {k: v for k, v in planned.items() if k not in ("alpha_s_deg", "beta_s_deg")}}


def _sensor_view(truth: dict[str, ChannelData], profile: RecordingProfile, t_touch: float,
                 rng: np.random.Generator, clock: float) -> dict[str, ChannelData]:
    """Sample the noiseless truth as the rig's sensors would: own rate and phase, noise, bias."""
    out = {}
    for name, spec in profile.channels.items():
        src = truth[name]
        t0 = max(src.t[0], t_touch - profile.pre_s)
        t1 = min(src.t[-1], t_touch + profile.post_s)
        ts = np.arange(t0 + rng.uniform(0, 1.0 / spec.rate_hz), t1, 1.0 / spec.rate_hz)
        raw = resample_raw(src, ts)
        noise = np.asarray(spec.noise)
        bias = rng.normal(0.0, np.asarray(spec.bias))
        if name == "pose":
            raw["pos"] = raw["pos"] + bias[:3] * [1, 1, 1] + rng.normal(0, noise[:3], size=raw["pos"].shape)
            rot = Rotation.from_rotvec(bias[3:] + rng.normal(0, noise[3:], size=(len(ts), 3)))
            raw["quat"] = (Rotation.from_quat(raw["quat"]) * rot).as_quat()
        elif name == "strokes":
            raw["stroke"] = raw["stroke"] + bias + rng.normal(0, noise, size=raw["stroke"].shape)
        elif name == "accel":
            raw["f"] = raw["f"] + bias + rng.normal(0, noise, size=raw["f"].shape)
        elif name == "imu":  # attitude estimate, gyros, accelerometers
            rot = Rotation.from_rotvec(bias[:3] + rng.normal(0, noise[:3], size=(len(ts), 3)))
            raw["quat"] = (Rotation.from_quat(raw["quat"]) * rot).as_quat()
            raw["w"] = raw["w"] + bias[3:6] + rng.normal(0, noise[3:6], size=raw["w"].shape)
            raw["f"] = raw["f"] + bias[6:9] + rng.normal(0, noise[6:9], size=raw["f"].shape)
        elif np.any(noise) or np.any(bias):
            raise DiagnoseError(f"the corpus has no sensor model for channel {name!r} with noise or bias")
        out[name] = ChannelData(t=np.round((ts + clock) * 1e9) / 1e9, raw=raw)
    return out


#: Central-difference span of the strokes for the crush speed, s.
CRUSH_DIFF_S = 0.010


def work_weighted_speed(t: Any, strokes: Any, t_touch: float, legs: list[int]) -> float | None:
    """Work-weighted stroke speed v_w = sum v^2 / sum |v| (m/s) of ``strokes`` (T, 8: both struts
    of legs 1-4, m, at times ``t`` s) on ``legs`` after ``t_touch`` (s); None without travel.

    A strut friction F(v) dissipates W = sum F(v) |v| dt, so its mean force over the travel is
    W / sum |v| dt: for Coulomb + viscous F_c + c_v |v| that is F_c + c_v v_w."""
    t = np.asarray(t, dtype=float)
    S = np.asarray(strokes, dtype=float).reshape(len(t), -1)
    keep = t >= t_touch
    t, S = t[keep], S[keep][:, [2 * (leg - 1) + j for leg in legs for j in (0, 1)]]
    if len(t) < 3:
        return None
    h = max(1, int(round(CRUSH_DIFF_S / float(t[1] - t[0]))))
    v = (S[h:] - S[:-h]) / (t[h:] - t[:-h])[:, None]
    travel = float(np.abs(v).sum())
    return float((v * v).sum() / travel) if travel > 0 else None


def _crush_speed(scored: dict[str, Any], run: Any, k: int, t_touch: float, leg: int | None) -> float | None:
    """The truth's own work-weighted crush speed (noiseless strokes) for a strut friction scored
    as F(1 m/s) (key ``scored`` {"F_at_1mps": ...}), else None (benchmark.crush_scored reads it)."""
    if set(scored) != {"F_at_1mps"}:
        return None
    tr = run.traj
    return work_weighted_speed(tr.t, np.asarray(tr.stroke[k]).reshape(len(tr.t), 8), t_touch,
                               [leg] if leg is not None else [1, 2, 3, 4])


def generate(n: int, seed: int, out_dir: str | Path, cfg: Any = None, profile: RecordingProfile = DROP_RIG,
             effects: list[type[Term]] | None = None, keep: Callable[[CorpusItem], bool] | None = None) -> Path:
    """Write ``out_dir/bags/rec_XXX`` and the answer key ``out_dir/key.yaml``; returns the key path.
    ``keep``: only the planned recordings it accepts (each keeps its own name and draws)."""
    from mars_lander_sim.core.config import load_lander_config

    out = Path(out_dir)
    if (out / "key.yaml").exists() or (out / "bags").exists():
        raise DiagnoseError(f"{out} already holds a corpus; not overwriting (choose another --out)")
    cfg = cfg if cfg is not None else load_lander_config()
    items = [it for it in plan(n, seed, effects) if keep is None or keep(it)]
    (out / "bags").mkdir(parents=True)
    env = {"environment": ENVIRONMENT}
    base = rig_config(cfg, env, DT_TRUTH, OUT_DT_TRUTH, SIM_SPAN)
    # samples sharing the base config (clean + extension effects) run as one batch
    batched = [it for it in items if it.effect is None or not hasattr(it.effect, "config_update")]
    single = [it for it in items if it not in batched]
    runs: dict[int, tuple[Any, int, list[Term]]] = {}
    groups: list[tuple[Any, list[CorpusItem]]] = [(base, batched)] + [
        (it.effect.config_update(base, it.theta), [it]) for it in single]  # type: ignore[union-attr]
    for gcfg, its in groups:
        if not its:
            continue
        kinds = sorted({it.effect for it in its if it.effect is not None}, key=lambda c: c.name)
        terms = []
        for cls in kinds:
            if hasattr(cls, "config_update"):
                continue
            th = np.zeros((len(its), len(cls.params)))
            for j, it in enumerate(its):
                th[j] = it.theta if it.effect is cls else [p.null for p in cls.params]
            terms.append((cls, th))
        conds = [LandingConditions(**it.true) for it in its]
        planes = {(it.true["alpha_s_deg"], it.true["beta_s_deg"]) for it in its}
        for pl in planes:  # one surface per batch: split by plane
            sel = [j for j, it in enumerate(its) if (it.true["alpha_s_deg"], it.true["beta_s_deg"]) == pl]
            run = run_terms(gcfg, [conds[j] for j in sel], tuple(np.deg2rad(pl)),
                            [(c, th[sel]) for c, th in terms], len(sel))
            for jj, j in enumerate(sel):
                runs[its[j].index] = (run, jj, run.terms)
    key: dict[str, Any] = {"seed": seed, "n": n, "profile": profile.name, "dt_truth_s": DT_TRUTH, "recordings": []}
    for it in items:
        run, k, objs = runs[it.index]
        truth = raw_channels(run, k, profile, profile.pre_s + 0.02)
        clock = float(it.rng.uniform(100.0, 1000.0))
        t_touch = float(run.t_touch[k])
        rec = Recording(profile=profile, setup=setup_dict(cfg, it.planned, profile),
                        channels=_sensor_view(truth, profile, t_touch, it.rng, clock))
        name = f"rec_{it.index:03d}"
        write_bag(rec, out / "bags" / name)
        onset = None
        if it.effect is not None:
            obj = next((o for o in objs if type(o) is it.effect), None)
            onset = obj.onset(k) if obj is not None else t_touch  # config changes act from first contact
            onset = t_touch if onset is None else onset
        eff = it.effect
        scored = {} if eff is None else (eff.scored_for(it.theta) if hasattr(eff, "scored_for") else
                                         dict(getattr(eff, "scored", {}) or {})
                                         or {p: {p: 1.0} for p in getattr(eff, "primary", ())})
        leg_of = None if eff is None else getattr(eff, "leg_for", None)  # TruthEffect: its ``leg`` parameter
        leg = None if leg_of is None else leg_of(it.theta)
        leg = None if leg is None else int(leg)
        key["recordings"].append({
            "bag": f"bags/{name}", "effect": None if eff is None else eff.name,
            "answer": "none" if eff is None else (eff.answer_for(it.theta) if hasattr(eff, "answer_for")
                                                  else getattr(eff, "answer", "unexplained")),
            "params": {} if eff is None else {p.name: float(v) for p, v in zip(eff.params, it.theta)},
            "answer_params": {} if eff is None else (
                eff.answer_params(it.theta) if hasattr(eff, "answer_params")
                else {p.name: float(v) for p, v in zip(eff.params, it.theta)}),
            "primary": [] if eff is None else list(getattr(eff, "primary", ())),
            "scored": scored,
            "leg": leg,
            "crush_speed_mps": None if eff is None else _crush_speed(scored, run, k, t_touch, leg),
            "touchdown_recording_s": t_touch + clock,
            "onset_recording_s": None if onset is None else onset + clock,
            "conditions": it.true,
        })
    kp = out / "key.yaml"
    kp.write_text(yaml.safe_dump(key, sort_keys=False))
    return kp

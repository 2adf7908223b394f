#!/usr/bin/env python3
"""How far ahead is a touchdown predictable? The model's own sensitivity for corpus recordings.

For each recording of a corpus (its key's TRUE conditions, the truth's numerics: a fixed step of
``corpus.DT_TRUTH`` = 1.25e-5 s, no effect), simulate the landing and copies with v_x changed by a
relative 1e-9 and 1e-6 (2.8 nm/s and 2.8 um/s at 2.8 m/s), and print, per window of time after
touchdown, the largest difference of attitude (deg), CoM position (mm) and footpad position (mm)
from the unperturbed run, and the *horizon*: the first time after touchdown at which the 1e-9 copy
departs from it by more than the drop rig's pose noise (0.3 mm on the CoM, 0.03 deg; profiles.DROP_RIG).
A landing whose 1e-9 copy departs within the record is chaotic there: no model, however exact, can
predict that recording past its horizon from conditions known to a few per cent, and the diagnosis
cannot read a departure there as a missing effect (docs/diagnose.md, "Predictability, session 18").

    python scripts/predictability.py CORPUS [--rec 0 4 8] [--steps 2.5e-5 6.25e-6 5e-5/5e-4] [--json OUT]

``--steps``: the same unperturbed landing at other numerics (a fixed step, or DT/DT_AFTER: the impact
step and the one after it, as the diagnosis simulates, 5e-5/5e-4), against the truth's.

Cost: three samples of 1 s at 1.25e-5 s per recording; 12 recordings took about 4 min wall at load 5-7.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.diagnose.corpus import DT_TRUTH, ENVIRONMENT, SIM_SPAN
from mars_lander_sim.diagnose.simchannels import rig_config, run_terms

RELATIVE = (1e-9, 1e-6)                        # relative changes of v_x, 1
WINDOWS_S = ((0.0, 0.2), (0.2, 0.4), (0.4, 0.6), (0.6, 1.0))  # after touchdown, s
POSE_NOISE_M, POSE_NOISE_DEG = 3e-4, 0.03      # the drop rig's pose noise (profiles.DROP_RIG)


def _series(traj, k: int, n_t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Attitude rotation vector (deg), CoM position (m), footpad positions (m) of sample k."""
    att = np.degrees(Rotation.from_quat(np.asarray(traj.quat[k]).reshape(-1, 4)).as_rotvec())
    return att, np.asarray(traj.pos[k]).reshape(-1, 3), np.asarray(traj.pad_pos[k]).reshape(n_t, -1)


def _divergence(t: np.ndarray, td: float, ref: tuple[np.ndarray, ...], other: tuple[np.ndarray, ...]) -> dict:
    """Per window after touchdown the largest attitude (deg), CoM (mm) and footpad (mm) difference of
    ``other`` from ``ref`` (``_series``), and the first time after touchdown it passes the pose noise (s)."""
    n = min(len(t), len(ref[0]), len(other[0]))
    t = t[:n]
    da, dp, dq = (np.abs(o[:n] - r[:n]).max(axis=1) for r, o in zip(ref, other))
    rows = []
    for lo, hi in WINDOWS_S:
        m = (t > td + lo) & (t <= td + hi)
        rows.append({"window_s": [lo, hi], "att_deg": float(da[m].max()), "com_mm": float(dp[m].max() * 1e3),
                     "pad_mm": float(dq[m].max() * 1e3)})
    over = (t > td) & ((dp > POSE_NOISE_M) | (da > POSE_NOISE_DEG))
    return {"windows": rows, "horizon_s": float(t[over][0] - td) if over.any() else None}


def parse_step(text: str) -> tuple[float, float | None]:
    """'DT' (a fixed step, s) or 'DT/DT_AFTER' (the impact step and the one after it, s: the diagnosis'
    numerics are 5e-5/5e-4); ValueError naming the text otherwise."""
    parts = text.split("/")
    try:
        vals = [float(x) for x in parts]
    except ValueError:
        vals = []
    if len(vals) not in (1, 2) or not all(math.isfinite(v) and v > 0 for v in vals):
        raise ValueError(f"--steps: {text!r} is not DT or DT/DT_AFTER with positive steps in s")
    return vals[0], (vals[1] if len(vals) == 2 else None)


def one(conditions: dict[str, float], cfg, steps: tuple[str, ...] = ()) -> dict:
    """The divergences of one recording's perturbed copies, and of the same landing at other ``steps``
    (``parse_step``), from the landing at ``cfg``'s numerics (module doc)."""
    plane = (math.radians(conditions["alpha_s_deg"]), math.radians(conditions["beta_s_deg"]))
    conds = [LandingConditions(**conditions)] + [
        LandingConditions(**{**conditions, "v_x": conditions["v_x"] * (1.0 + r)}) for r in RELATIVE]
    run = run_terms(cfg, conds, plane, [], len(conds), parallel=False)
    t = np.asarray(run.traj.t)
    td = float(run.t_touch[0])
    ref = _series(run.traj, 0, len(t))
    out: dict = {"alpha_s_deg": conditions["alpha_s_deg"], "t_touch_s": td, "copies": {}}
    for k, rel in enumerate(RELATIVE, start=1):
        out["copies"][f"{rel:.0e}"] = _divergence(t, td, ref, _series(run.traj, k, len(t)))
    for text in steps:
        dt, dt_after = parse_step(text)
        other = run_terms(rig_config(load_lander_config(), {"environment": ENVIRONMENT}, dt, 5e-4, SIM_SPAN,
                                     dt_after=dt_after), conds[:1], plane, [], 1, parallel=False)
        out["copies"][f"step {text}"] = _divergence(t, td, ref, _series(other.traj, 0, len(np.asarray(other.traj.t))))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus", type=Path, help="a corpus directory (key.yaml and bags/)")
    ap.add_argument("--rec", type=int, nargs="*", default=None, help="recording indices (default: all)")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    ap.add_argument("--steps", nargs="*", default=[], metavar="DT[/DT_AFTER]",
                    help="also the unperturbed landing at these steps, s (e.g. 2.5e-5 6.25e-6 5e-5/5e-4)")
    args = ap.parse_args(argv)
    try:
        for text in args.steps:
            parse_step(text)
    except ValueError as err:
        print(f"predictability: {err}", file=sys.stderr)
        return 2
    key_file = args.corpus / "key.yaml"
    if not key_file.is_file():
        print(f"predictability: no key.yaml in {args.corpus}", file=sys.stderr)
        return 2
    recs = yaml.safe_load(key_file.read_text())["recordings"]
    idx = args.rec if args.rec is not None else list(range(len(recs)))
    cfg = rig_config(load_lander_config(), {"environment": ENVIRONMENT}, DT_TRUTH, 5e-4, SIM_SPAN)
    result = {}
    for i in idx:
        r = recs[i]
        res = one(r["conditions"], cfg, tuple(args.steps))
        name = Path(r["bag"]).name
        result[name] = {**res, "effect": r.get("effect")}
        for rel, c in res["copies"].items():
            h = "none within the record" if c["horizon_s"] is None else f"{c['horizon_s'] * 1e3:.0f} ms"
            cells = "  ".join(f"[{w['window_s'][0]:.1f},{w['window_s'][1]:.1f}] s {w['att_deg']:.4f} deg "
                              f"{w['com_mm']:.3f} / {w['pad_mm']:.3f} mm" for w in c["windows"])
            what = rel if rel.startswith("step") else f"dv_x/v_x {rel}"
            print(f"{name} slope {res['alpha_s_deg']:.0f} deg  {what}: horizon {h};  {cells}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

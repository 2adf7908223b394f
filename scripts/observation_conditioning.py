#!/usr/bin/env python3
"""How well-conditioned is an observation of the equal-physics reference set? (issue 13)

The equal-physics check (test/test_equal_physics.py, scripts/equal_physics_check.py) judges a new
integrator against a converged solution (1.25e-5 s) within 1 mm / 0.1 deg / 1 %. Where the
observation itself moves by a large part of that tolerance when the touchdown changes by far less
than anything an integrator's error amounts to, the line says little about the integrator. This
script runs campaign samples of that set (its pins REF_LANDER, REF_TERRAIN_PRESET) at one fine step
with the vertical touchdown speed v_h changed by relative amounts (default +-1e-9, +-1e-6, +1e-4:
3 nm/s to 0.3 mm/s at ~3 m/s) and prints the six observations of each copy and their difference
from the unperturbed run, plus the stored converged solution and its 2.5e-5 s twin where the
sample is in test/data/equal_physics_converged.npz.

    python scripts/observation_conditioning.py 297:on 202:off [--dt 1.25e-5] [--eps 1e-9 -1e-9 1e-6]

Cost: one batch of len(eps) + 1 landings of 10 s per sample at --dt (~20-40 CPU s at 1.25e-5 s).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

import test_equal_physics as EP  # noqa: E402  (the pins and the observation rows of the equal-physics test)

EPS = (1e-9, -1e-9, 1e-6, -1e-6, 1e-4)
#: SI -> printed units of EP.TOLERANCES' columns: mm, mm, deg, mm, m/s^2, deg
SCALE = np.array([1e3, 1e3, 180 / np.pi, 1e3, 1.0, 180 / np.pi])
UNITS = ("mm", "mm", "deg", "mm", "m/s^2", "deg")


def parse_sample(text: str) -> tuple[int, bool]:
    """'297:on' -> (297, True); raises ValueError with the reason."""
    k, sep, arm = text.partition(":")
    if not sep or arm not in ("on", "off") or not k.isdigit():
        raise ValueError(f"sample {text!r}: expected K:on or K:off (K a campaign sample index)")
    return int(k), arm == "on"


def run(k: int, on: bool, dt: float, eps: tuple[float, ...]) -> tuple[np.ndarray, list[str]]:
    """Observations (len(eps) + 1, 6) SI and failures of sample k, unperturbed first."""
    from mars_lander_sim.campaign.config import load_campaign_config
    from mars_lander_sim.campaign.engine import build_terrain, load_lander
    from mars_lander_sim.campaign.seeds import draw_samples
    from mars_lander_sim.campaign.table import CONDITION_FIELDS
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_sim.core.criteria import observations
    from mars_lander_sim.core.simulate import simulate

    cfg = load_campaign_config(None, samples=k + 1, workers=1)
    cfg = cfg.model_copy(update={"terrain": cfg.terrain.model_copy(update={"preset": EP.REF_TERRAIN_PRESET})})
    lander = load_lander(cfg).with_updates(**{**EP.REF_LANDER, "sim.dt_impact": dt})
    d = draw_samples(cfg, [k])
    rel = np.array((0.0, *eps))
    vals = {f: np.repeat(np.asarray(d.values[f], dtype=float), rel.size) for f in CONDITION_FIELDS}
    vals["v_h"] = vals["v_h"] * (1.0 + rel)
    site = np.repeat(np.atleast_2d(d.site_xy), rel.size, axis=0)
    surface = build_terrain(cfg)
    tr = simulate(lander, ConditionsBatch(**vals), surface, site, thrusters_on=on, t_end=cfg.t_end_s)
    o = observations(tr, surface, lander)
    return EP._obs_row(o), [str(f) for f in np.asarray(o.failure)]


def stored(k: int, on: bool) -> tuple[np.ndarray, np.ndarray] | None:
    """(converged, 2.5e-5 s twin) of sample k from the stored converged solution, SI, or None."""
    conv = EP.load_converged()
    sel = np.flatnonzero((conv["mc_sample"] == k) & (conv["mc_thrusters_on"] == on))
    return (conv["mc_obs"][sel[0]], conv["mc_obs_half"][sel[0]]) if sel.size else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("samples", nargs="+", help="campaign samples as K:on or K:off")
    ap.add_argument("--dt", type=float, default=1.25e-5, help="fine step sim.dt_impact, s (default: the converged 1.25e-5)")
    ap.add_argument("--eps", type=float, nargs="+", default=list(EPS), help="relative changes of v_h")
    args = ap.parse_args(argv)
    try:
        picks = [parse_sample(s) for s in args.samples]
        if not (np.isfinite(args.dt) and 0 < args.dt <= 1e-3):
            raise ValueError(f"--dt {args.dt}: expected a fine step in (0, 1e-3] s")
        if not all(np.isfinite(e) and abs(e) < 0.1 for e in args.eps):
            raise ValueError(f"--eps {args.eps}: expected finite relative changes below 0.1")
    except ValueError as err:
        print(f"observation_conditioning: error: {err}", file=sys.stderr)
        return 2
    head = " ".join(f"{n:>11s}" for n, _, _ in EP.TOLERANCES)
    for k, on in picks:
        obs, fails = run(k, on, args.dt, tuple(args.eps))
        print(f"sample {k} {'on' if on else 'off'}, fine step {args.dt:g} s, v_h x (1 + eps); units "
              f"{' '.join(UNITS)}\n{'':>12s}{head}  failure")
        ref = stored(k, on)
        if ref is not None:
            for name, row in (("converged", ref[0]), ("2.5e-5 twin", ref[1])):
                print(f"{name:>12s}" + " ".join(f"{x:11.4f}" for x in row * SCALE))
        for e, row, f in zip((0.0, *args.eps), obs, fails):
            print(f"{e:>+12.0e}" + " ".join(f"{x:11.4f}" for x in row * SCALE) + f"  {f}")
        dev = np.abs(obs[1:] - obs[0]) * SCALE
        print(f"{'max |diff|':>12s}" + " ".join(f"{x:11.4f}" for x in dev.max(axis=0)) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

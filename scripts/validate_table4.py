#!/usr/bin/env python3
"""The paper's two drop tests (Table 4, Section 5): per-leg strokes D_S and H_M beside the
paper's summary (H_M: the body frame's origin O_m, core.criteria.h_m; mean stroke error 2.80 mm = 10.5 % relative, so a mean stroke near 26.7 mm;
H_M error 2.17 mm = 0.25 %, so H_M near 868 mm). Our copy of the paper has no per-leg values
(Fig. 12's data), so only the implied means can be compared.

    python scripts/validate_table4.py [--json]
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from mars_lander_sim.core.criteria import h_m
from mars_lander_sim.core.landing import run_landing, setup_landing

PAPER_MEAN_STROKE_MM = 2.80 / 0.105   # implied by 2.80 mm absolute = 10.5 % relative
PAPER_H_M_MM = 2.17 / 0.0025          # implied by 2.17 mm absolute = 0.25 % relative


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rows = {}
    for name in ("table4-1", "table4-2"):
        s = setup_landing(name)
        traj, obs = run_landing(s)
        strokes = traj.stroke[0, -1] * 1e3
        rows[name] = {"strokes_mm": np.round(strokes, 2).tolist(), "mean_stroke_mm": float(strokes.mean()),
                      "leg_mean_mm": np.round(strokes.mean(axis=1), 2).tolist(), "H_M_mm": float(h_m(traj, s.surface, s.cfg.mass.com_offset)[0]) * 1e3,
                      "alpha_e_max_deg": float(np.rad2deg(obs.alpha_e_max[0])), "a_max": float(obs.a_max[0])}
    both = np.mean([r["mean_stroke_mm"] for r in rows.values()])
    hm = np.mean([r["H_M_mm"] for r in rows.values()])
    if a.json:
        print(json.dumps({"cases": rows, "mean_stroke_mm": both, "H_M_mm": hm}, indent=2))
        return
    for name, r in rows.items():
        legs = "; ".join(f"leg {i + 1}: {p[0]:.1f}/{p[1]:.1f}" for i, p in enumerate(np.reshape(r["strokes_mm"], (4, 2))))
        print(f"{name}: D_S [mm] {legs}; mean {r['mean_stroke_mm']:.1f} mm; H_M {r['H_M_mm']:.1f} mm; "
              f"alpha_Emax {r['alpha_e_max_deg']:.2f} deg; A_max {r['a_max']:.1f} m/s^2")
    print(f"mean stroke over both cases: ours {both:.1f} mm, paper-implied {PAPER_MEAN_STROKE_MM:.1f} mm "
          f"({100 * (both / PAPER_MEAN_STROKE_MM - 1):+.0f} %)")
    print(f"mean H_M: ours {hm:.1f} mm, paper-implied {PAPER_H_M_MM:.0f} mm ({hm - PAPER_H_M_MM:+.1f} mm)")


if __name__ == "__main__":
    main()

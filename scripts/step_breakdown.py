#!/usr/bin/env python3
"""Where the in-contact fine step's work goes, rig against lander: branch counts and the disc's cost.

    python scripts/step_breakdown.py BAG [--t-end 0.5] [--reps 5]

Two parts (docs/performance.md, "The in-contact step, session 20 (step20)"):

1. counts: runs one sample of recording BAG's touchdown (scripts/bench_step_batch.py's setup: the
   diagnosis' numerics, from t = 0 to --t-end s) through the kernel in pure Python (a child
   process with NUMBA_DISABLE_JIT=1; about 40 s for 0.5 s), once on the rig's environment and once
   on the lander config's, with the force laws wrapped to count: disc calls and the disc points
   that penetrate (each runs the normal, damping and friction law), discs by their number of
   penetrating points, the nozzle disc's calls, the secondary struts' branches (loading / unloading
   / end stop, force or none) and the rod hinge's (yield or elastic). Printed per environment, per
   fine step.
2. the disc's cost: the same runs record every `contact_disc` call's inputs; the compiled
   `forces.contact_disc` is then timed on them (one compiled loop over the recorded calls, the least
   CPU of --reps), ns per call and per penetrating point.

Times are CPU s (time.process_time) of this process; the counts do not depend on the machine.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _child(bag: str, env_name: str, t_end: float, out: str) -> None:
    """Pure-Python run (NUMBA_DISABLE_JIT=1 set by the parent) with counting wrappers; writes the counts
    (JSON) and the recorded disc inputs (npz) to out + .json / .npz."""
    sys.path.insert(0, str(ROOT / "scripts"))
    sys.path.insert(0, str(ROOT))
    import bench_step_batch as bsb

    from mars_lander_sim.core.model import forces as Fm
    from mars_lander_sim.core.model import kernel as K

    cnt: collections.Counter[str] = collections.Counter()
    rows: list[list[float]] = []
    arrs: dict[str, Any] = {}
    o_disc, o_ss, o_rm, o_nz = Fm.disc_forces, K.secondary_strut, K.rod_moment, K.nozzle_contact
    o_ramp = Fm.soil_ramp  # called once per penetrating point (disc and nozzle)
    where = ["disc"]

    def ramp(r: float, d: float) -> float:
        cnt["points_" + where[0]] += 1
        return o_ramp(r, d)

    def disc(par: Any, pow_tab: Any, off: Any, w: Any, H: Any, GX: Any, GY: Any, Hb: Any, org: Any, n: int, ip: int,
             res: float, disc_r: float, *s: Any) -> Any:
        where[0] = "disc"
        if not arrs:
            arrs.update(par=par.copy(), pow_tab=pow_tab.copy(), disc_off=off.copy(), disc_w=w.copy(), H=H.copy(),
                        GX=GX.copy(), GY=GY.copy(), Hb=Hb.copy(), org=org.copy(), res=np.array(res), disc_r=np.array(disc_r))
        rows.append([n, ip] + [float(x) for x in s[:12]] + [float(s[-1][0]), float(s[-1][1])])
        before = cnt["points_disc"]
        out_ = o_disc(par, pow_tab, off, w, H, GX, GY, Hb, org, n, ip, res, disc_r, *s)
        cnt["disc_calls"] += 1
        cnt[f"discs_with_{cnt['points_disc'] - before:02d}_points"] += 1
        return out_

    def nozzle(*a: Any) -> Any:
        where[0] = "nozzle"
        cnt["nozzle_calls"] += 1
        return o_nz(*a)

    def strut(D: float, dmax: float, Lsd: float, ext: float, ks: float, cs: float, rigid: bool, tab: Any, xmax: float,
              stop_k: float, ku: float = -1.0) -> Any:
        b = "stop" if (stop_k > 0 and D > xmax) else ("load" if D >= dmax else "unload")
        out_ = o_ss(D, dmax, Lsd, ext, ks, cs, rigid, tab, xmax, stop_k, ku)
        cnt[f"strut_{b}_{'force' if out_[0] != 0.0 else 'none'}"] += 1
        return out_

    def rod(a: float, alp: float, *rest: Any) -> Any:
        out_ = o_rm(a, alp, *rest)
        cnt["rod_" + ("yield" if out_[1] != alp else "elastic")] += 1
        return out_

    # the pure-Python kernel looks these up at each call
    for mod, name, fn in ((Fm, "soil_ramp", ramp), (K, "disc_forces", disc), (K, "secondary_strut", strut),
                          (K, "rod_moment", rod), (K, "nozzle_contact", nozzle)):
        setattr(mod, name, fn)
    env = None if env_name == "rig" else json.loads(env_name) if env_name.startswith("{") else None
    cfg, cond, plane = bsb.setup(Path(bag), t_end, env_name != "lander", env)
    r = bsb.one(cfg, cond, plane, 1, "none")
    cnt["fine_steps"] = int(r["fine"])
    Path(out + ".json").write_text(json.dumps(dict(cnt)))
    np.savez(out + ".npz", rows=np.array(rows), **arrs)


def time_disc(npz: Path, reps: int) -> tuple[float, int]:
    """CPU ns per call of the compiled `forces.contact_disc` over the recorded calls, and the calls."""
    from numba import njit

    from mars_lander_sim.core.model import forces as Fm
    from mars_lander_sim.core.model.patch import FASTMATH

    cd = Fm.contact_disc

    @njit(fastmath=FASTMATH)
    def loop(rows: Any, par: Any, pow_tab: Any, off: Any, w: Any, H: Any, GX: Any, GY: Any, Hb: Any, org: Any,
             res: float, disc_r: float, k_rep: int) -> float:
        C = np.zeros((3, 3)); sf = np.zeros(2, dtype=np.int64); pts = np.zeros((off.shape[0], 7))  # noqa: E702
        acc = 0.0
        for _ in range(k_rep):
            for k in range(rows.shape[0]):
                r = rows[k]
                sf[0] = 0; sf[1] = 0  # noqa: E702
                F0, F1, F2, S, g, va, nl = cd(par, pow_tab, off, w, H, GX, GY, Hb, org, int(r[0]), int(r[1]), res, disc_r,
                                              r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11], r[12], r[13],
                                              C, sf, r[14] > 0.5, pts, r[15] > 0.5)
                acc += F0 + F1 + F2 + S[5] + C[2, 2] + nl
        return acc

    d = np.load(npz)
    args = (d["rows"], d["par"], d["pow_tab"], d["disc_off"], d["disc_w"], d["H"], d["GX"], d["GY"], d["Hb"], d["org"],
            float(d["res"]), float(d["disc_r"]))
    loop(*args, 1)  # compile (untimed)
    best = 1e300
    for _ in range(reps):
        c0 = time.process_time()
        loop(*args, 5)
        best = min(best, time.process_time() - c0)
    n = int(d["rows"].shape[0])
    return 1e9 * best / (5 * n), n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", type=Path)
    ap.add_argument("--t-end", type=float, default=0.5)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(str(args.bag), args.child[0], args.t_end, args.child[1])
        return 0
    sys.path.insert(0, str(ROOT))
    from mars_lander_sim.common.errors import LanderError
    from mars_lander_sim.diagnose.recording import read_bag

    try:  # bad input: one line before the two children start
        if not (np.isfinite(args.t_end) and 0.0 < args.t_end <= 10.0):
            raise ValueError(f"--t-end {args.t_end}: expected a duration in (0, 10] s")
        if args.reps < 1:
            raise ValueError(f"--reps {args.reps}: expected at least 1")
        read_bag(args.bag)
    except (ValueError, LanderError) as err:
        print(f"step_breakdown: error: {err}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        res: dict[str, dict[str, int]] = {}
        for name in ("rig", "lander"):
            out = str(Path(tmp) / name)
            env = dict(os.environ, NUMBA_DISABLE_JIT="1")
            subprocess.run([sys.executable, __file__, str(args.bag), "--t-end", str(args.t_end), "--child", name, out],
                           env=env, check=True)
            res[name] = json.loads(Path(out + ".json").read_text())
            ns, calls = time_disc(Path(out + ".npz"), args.reps)
            c = res[name]
            steps = max(c["fine_steps"], 1)
            pts = c.get("points_disc", 0)
            print(f"== {name}: {steps} fine steps; per step: {pts / steps:.1f} penetrating disc points of "
                  f"{c['disc_calls'] / steps:.0f} discs x 19, nozzle calls {c.get('nozzle_calls', 0) / steps:.2f}")
            print("   discs by penetrating points: " + ", ".join(
                f"{k[11:13]}: {v / c['disc_calls']:.3f}" for k, v in sorted(c.items()) if k.startswith("discs_with_")))
            print("   per step: " + ", ".join(f"{k} {v / steps:.2f}" for k, v in sorted(c.items())
                                              if k.startswith(("strut_", "rod_"))))
            print(f"   compiled contact_disc on the {calls} recorded calls: {ns:.0f} ns per call, "
                  f"{4 * ns / 1e3:.2f} us per step (4 pads), {ns * calls / max(pts, 1):.1f} ns per penetrating point "
                  f"(all of a call's cost over its points)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

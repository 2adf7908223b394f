#!/usr/bin/env python3
"""Generate the equal-physics reference (test/data/equal_physics_ref.npz) from a code tree.

The reference holds the six observations (L_min, H_min, alpha_E max, D_S max, A_max, psi, all
SI: m, m, rad, m, m/s^2, rad) and the failure verdict of
- every named case of config/cases.yaml, with the thrusters on and off (plane surfaces), and
- the first SAMPLES samples of the default campaign (config/campaign.yaml), both arms, run
  through the campaign engine's `run_task` in batches of the default batch size, one process.

It was generated ONCE with the code before the speed work of issue 13 (commit f2824c1, the
layout before the issue-12 file move) and must be regenerated only when the physics is meant
to change (say why in the commit message):

    git worktree add /work/scratch/old f2824c1
    PYTHONPATH=/work/scratch/old nice -n 10 python scripts/make_equal_physics_ref.py \
        --samples 300 --out test/data/equal_physics_ref.npz
    PYTHONPATH=/work/scratch/old python scripts/make_equal_physics_ref.py --add-fine

The second command adds the named cases run by the same old code with the fine step
throughout (sim.dt = sim.dt_impact): where the old code's own step error exceeds a tolerance
(A_max at the second impact of near-tip / tip-over: 1.2 %), the test accepts agreement with
that finer old result instead.

The script imports whichever `mars_lander_sim` is first on sys.path (old flat layout or the
layered one) and records that tree's commit in the file. test/test_equal_physics.py compares
the current code against it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

OBS = ("l_min_m", "h_min_m", "alpha_e_max_rad", "d_s_max_m", "a_max_mps2", "psi_rad")


def _imports():
    """(setup_landing, run_landing, load_cases) from the layered or the old flat layout."""
    try:
        from mars_lander_sim.core.conditions import load_cases
        from mars_lander_sim.core.landing import run_landing, setup_landing
    except ImportError:  # the old layout (before commit dc37565)
        from mars_lander_sim.conditions import load_cases  # type: ignore[no-redef]
        from mars_lander_sim.landing import run_landing, setup_landing  # type: ignore[no-redef]
    return setup_landing, run_landing, load_cases


def named_cases(fine: bool = False) -> dict[str, np.ndarray]:
    """Observations of every named case, thrusters on and off: arrays over (case, arm).

    fine: run with sim.dt = sim.dt_impact (the fine step throughout), which measures the
    reference's own step error; keys then end in `_fine`."""
    setup_landing, run_landing, load_cases = _imports()
    names, arms, rows, fails = [], [], [], []
    for name in sorted(load_cases()):
        for on in (True, False):
            s = setup_landing(name, thrusters=on)
            if fine:
                s = setup_landing(name, thrusters=on, overrides={"sim.dt": s.cfg.sim.dt_impact})
            _, o = run_landing(s)
            names.append(name)
            arms.append(on)
            rows.append([float(o.l_min[0]), float(o.h_min[0]), float(o.alpha_e_max[0]),
                         float(o.d_s_max[0]), float(o.a_max[0]), float(o.psi[0])])
            fails.append(str(o.failure[0]))
    tag = "_fine" if fine else ""
    return {"case_name": np.array(names), "case_thrusters_on": np.array(arms),
            f"case_obs{tag}": np.array(rows), f"case_failure{tag}": np.array(fails)}


def campaign_samples(samples: int) -> dict[str, np.ndarray]:
    """Observations of samples 0..samples-1 of the default campaign, both arms, in-process."""
    from mars_lander_sim.campaign.config import config_hash, load_campaign_config
    from mars_lander_sim.campaign.engine import RunSpec, Task, run_task

    cfg = load_campaign_config(None, samples=samples, workers=1)
    spec = RunSpec(cfg, config_hash(cfg, {}, {}))
    cols: dict[str, list[np.ndarray]] = {}
    for on in (True, False):
        for i in range(0, samples, cfg.batch_size):
            out = run_task(spec, Task(on, tuple(range(i, min(i + cfg.batch_size, samples)))))
            for k in ("sample", "thrusters_on", *OBS, "failure"):
                cols.setdefault(k, []).append(np.asarray(out[k]))
    c = {k: np.concatenate(v) for k, v in cols.items()}
    return {"mc_sample": c["sample"].astype(np.int64), "mc_thrusters_on": c["thrusters_on"].astype(bool),
            "mc_obs": np.column_stack([c[k].astype(float) for k in OBS]),
            "mc_failure": c["failure"].astype(str)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=300)
    ap.add_argument("--out", default="test/data/equal_physics_ref.npz")
    ap.add_argument("--add-fine", action="store_true",
                    help="only add the named cases at the fine step (case_obs_fine) to an existing --out")
    a = ap.parse_args(argv)
    if a.add_fine:
        with np.load(a.out, allow_pickle=False) as z:
            old = {k: z[k] for k in z.files}
        fine = named_cases(fine=True)
        assert list(fine["case_name"]) == list(old["case_name"])
        old.update(case_obs_fine=fine["case_obs_fine"], case_failure_fine=fine["case_failure_fine"])
        meta = json.loads(str(old["meta"]))
        meta["fine_commit"] = subprocess.run(["git", "-C", str(Path(__import__("mars_lander_sim").__file__).resolve().parents[1]),
                                              "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
        old["meta"] = np.array(json.dumps(meta))
        np.savez_compressed(a.out, **old)
        print(json.dumps(meta))
        return 0
    import mars_lander_sim

    tree = Path(mars_lander_sim.__file__).resolve().parents[1]
    commit = subprocess.run(["git", "-C", str(tree), "rev-parse", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    t0 = time.perf_counter()
    data = named_cases()
    t1 = time.perf_counter()
    data.update(campaign_samples(a.samples))
    t2 = time.perf_counter()
    meta = {"commit": commit, "tree": str(tree), "samples": a.samples, "obs": list(OBS),
            "named_cases_s": round(t1 - t0, 1), "campaign_s": round(t2 - t1, 1)}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(a.out, meta=np.array(json.dumps(meta)), **data)
    print(json.dumps(meta))
    return 0


if __name__ == "__main__":
    sys.exit(main())

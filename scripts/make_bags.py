#!/usr/bin/env python3
"""Make the example bags of bags/ (never hand-edited): in-process landings, graph messages.

Each bag is what `mars-lander graph --record` writes for the same landing (the same
LockstepRun builds every message: /clock, /lander/imu, /lander/pose, /lander/state,
/lander/phase, /gnc/thrust_cmd from the in-process paper law, /terrain/description,
/lander/observations), with the run's config in metadata custom_data. To keep them small the
output step is coarsened to 10 ms (sim.output_dt=0.01; the physics step is unchanged).

    python scripts/make_bags.py [--out bags] [--only NAME]

Re-run after a model change; test/test_bagio_examples.py rebuilds one and compares by value.
"""
from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

#: name -> (case, t_end s, extra config overrides)
EXAMPLES: dict[str, tuple[str, float, dict]] = {
    "nominal": ("nominal", 3.0, {}),
    "near-tip": ("near-tip", 3.0, {}),
}
SMALL = {"sim.output_dt": 0.01}


def make_bag(name: str, out_dir: Path) -> Path:
    """Write bag ``out_dir/name`` (replacing it); returns its path."""
    from mars_lander_gnc.law import PaperAttitudeLaw
    from mars_lander_sim.ros import bagio, graphmsgs as gm
    from mars_lander_sim.ros.graph import resolve_landing
    from mars_lander_sim.ros.lockstep import LockstepRun, run_in_process

    case, t_end, extra = EXAMPLES[name]
    lg = resolve_landing(case, overrides={**SMALL, **extra}, t_end=t_end)
    path = out_dir / name
    if path.exists():
        shutil.rmtree(path)
    run = LockstepRun(lg.cfg, lg.conditions, lg.plane(), lg.site,
                      thrusters_on=lg.thrusters_on, t_end=lg.t_end)
    with bagio.BagWriter(path) as w:
        for key, value in lg.custom_data().items():
            w.set_custom_data(key, value)
        for topic in bagio.TOPIC_TYPES:
            w.add_topic(topic, bagio.TOPIC_TYPES[topic])
        w.write("/terrain/description", 0, gm.description_msg(0, lg.plane(), "dynamics_node:plane"))

        def sink(topic: str, msg: object) -> None:
            stamp = getattr(msg, "header", None) or msg.clock  # type: ignore[attr-defined]
            w.write(topic, gm.stamp_ns(stamp), msg)

        run_in_process(run, PaperAttitudeLaw(), sink)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=REPO / "bags")
    parser.add_argument("--only", choices=sorted(EXAMPLES), default=None)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in [args.only] if args.only else EXAMPLES:
        path = make_bag(name, args.out)
        size = sum(f.stat().st_size for f in path.iterdir())
        print(f"{path}: {size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())

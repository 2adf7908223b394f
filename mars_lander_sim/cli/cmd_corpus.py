"""`mars-lander corpus`: concealed-effect recordings (bags) and, apart, their answer key.

Progress (tqdm on stderr, off with --quiet or when stderr is not a terminal) counts the
recordings written under OUT/bags; before the first one appears the bar shows the time spent
simulating (the corpus is simulated in batches first, then written).
"""
from __future__ import annotations

import argparse
import contextlib
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

MAX_RECORDINGS = 10_000


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `corpus` subcommand."""
    p = subparsers.add_parser(
        "corpus", help="make drop-rig recordings with hidden effects and a separate answer key",
        description="Simulate 'real' drop-rig recordings from the truth model (nominal + hidden effects of "
                    "mars_lander_sim.diagnose.truth, finer step), with the profile's noise, bias, clock offset "
                    "and rates. Writes OUT/bags/rec_XXX and OUT/key.yaml (docs/diagnose.md).")
    p.add_argument("--n", type=int, default=30, help="number of recordings (default 30)")
    p.add_argument("--seed", type=int, default=0, help="seed (recording k is the same for any n)")
    p.add_argument("--out", required=True, help="new directory (refused if it holds a corpus)")
    p.add_argument("--config", help="lander YAML (default config/lander.yaml)")
    p.add_argument("--truth-effect", action="append", default=None, metavar="NAME|PKG.MOD:CLASS",
                   help="use only these truth effects (names or dotted paths); repeatable")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


@contextlib.contextmanager
def watch_recordings(bags: Path, n: int, quiet: bool) -> Iterator[None]:
    """A tqdm bar of the rec_* directories appearing under ``bags`` (polled every 0.5 s)."""
    if quiet or not sys.stderr.isatty():
        yield
        return
    from tqdm import tqdm

    stop = threading.Event()
    bar = tqdm(total=n, desc="corpus (simulating, then writing)", unit=" bags", file=sys.stderr, leave=False)

    def poll() -> None:
        while not stop.wait(0.5):
            done = sum(1 for _ in bags.glob("rec_*")) if bags.is_dir() else 0
            bar.update(max(0, done - bar.n))
            bar.refresh()

    thread = threading.Thread(target=poll, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=2.0)
        bar.close()


def run(args: argparse.Namespace) -> int:
    """Generate the corpus; print where the bags and the key are."""
    from mars_lander_sim.common.errors import DiagnoseError
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.truth import truth_effects

    if not 1 <= args.n <= MAX_RECORDINGS:
        raise DiagnoseError(f"--n must be between 1 and {MAX_RECORDINGS} recordings (got {args.n})")
    if args.seed < 0:
        raise DiagnoseError(f"--seed must be a non-negative integer (got {args.seed})")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise DiagnoseError(f"--out {out} is a file, not a directory")
    cfg = load_lander_config(args.config)

    effects = truth_effects(args.truth_effect) if args.truth_effect else None
    with watch_recordings(out / "bags", args.n, args.quiet):
        key = generate(args.n, args.seed, args.out, cfg=cfg, effects=effects)
    print(f"wrote {args.n} recordings under {key.parent / 'bags'} and the answer key {key}")
    return 0

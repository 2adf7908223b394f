"""`mars-lander corpus`: concealed-effect recordings (bags) and, apart, their answer key."""
from __future__ import annotations

import argparse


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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Generate the corpus; print where the bags and the key are."""
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.truth import truth_library

    effects = None
    if args.truth_effect:
        lib = truth_library([s for s in args.truth_effect if ":" in s])
        from mars_lander_sim.common.errors import DiagnoseError
        names = [s if ":" not in s else s for s in args.truth_effect]
        effects = []
        for s in names:
            cls = next((c for c in lib.values() if s in (c.name, f"{c.__module__}:{c.__qualname__}")), None)
            if cls is None:
                raise DiagnoseError(f"unknown truth effect {s!r} (known: {', '.join(sorted(lib))})")
            effects.append(cls)
    key = generate(args.n, args.seed, args.out, cfg=load_lander_config(args.config), effects=effects)
    print(f"wrote {args.n} recordings under {key.parent / 'bags'} and the answer key {key}")
    return 0

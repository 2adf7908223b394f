"""How visible each concealed effect of a corpus is, before any diagnosis (issue 16).

    python scripts/effect_visibility.py CORPUS [--truth-effect NAME|PKG.MOD:CLASS ...] [--only I,J] [--json OUT]

CORPUS: a directory written by `mars-lander corpus`; pass the same --truth-effect list, in the same
order, that made it (none: the library's built-in rotation). Prints per affected recording the
matched-filter SNR of the effect's exact signature in white sensor noise (an upper bound on any
detector: diagnose/visibility.py), the same against the log sheet's dispersion of the touchdown
conditions as well (what no error in them can mimic), per channel, the best signal, and the first time after touchdown
a signal departs by more than 3 sigma against the key's onset. With --json the rows are written too
(scripts/diagnose_outside_eval.py summary shows them when OUT is CORPUS/visibility.json).
Cost: one batch of 11 truth simulations per affected recording (~5-10 CPU s).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("corpus", type=Path, help="corpus directory (bags/ and key.yaml)")
    ap.add_argument("--truth-effect", action="append", default=[], metavar="NAME|PKG.MOD:CLASS",
                    help="the corpus' effects, in the order it was generated with (repeat)")
    ap.add_argument("--only", default=None, metavar="I,J", help="only these recording indices")
    ap.add_argument("--json", type=Path, default=None, metavar="OUT", help="write the rows as JSON")
    args = ap.parse_args(argv)
    from mars_lander_sim.common.errors import DiagnoseError
    from mars_lander_sim.diagnose.truth import truth_effects
    from mars_lander_sim.diagnose.visibility import effect_visibility

    try:
        if not (args.corpus / "key.yaml").is_file():
            raise DiagnoseError(f"{args.corpus} holds no key.yaml: not a corpus directory")
        effects = truth_effects(args.truth_effect) if args.truth_effect else None
        only = [int(x) for x in args.only.split(",")] if args.only else None
        rows = effect_visibility(args.corpus, effects, only)
    except (DiagnoseError, ValueError) as err:
        print(f"effect_visibility: {err}", file=sys.stderr)
        return 2
    for r in rows:
        ch = " ".join(f"{k} {v:.1f}" for k, v in r["snr_channels"].items())
        fv = "-" if r["first_visible_s"] is None else f"{1e3 * r['first_visible_s']:.0f}"
        ko = "-" if r["key_onset_s"] is None else f"{1e3 * r['key_onset_s']:.0f}"
        print(f"rec_{r['index']:03d} {r['effect']:<22} SNR {r['snr']:8.1f}  given conditions {r['snr_given_conditions']:8.1f}  ({ch})  best {r['best_signal']} "
              f"{r['best_signal_snr']:.1f}  visible from {fv} ms (key onset {ko} ms)")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, allow_nan=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())

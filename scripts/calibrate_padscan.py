"""Calibrate the pad scan's detection threshold (padforce.THRESHOLD) on clean recordings, check it held out.

    python scripts/calibrate_padscan.py stats CORPUS_DIR [...] --out STATS_DIR [--only rec_006,...] [--statistic-only] [--affected]
    python scripts/calibrate_padscan.py fit --cal STATS_DIR [...] [--held-out STATS_DIR ...]
                                            [--alpha 0.01] [--margin 1.1] [--threshold T]
    python scripts/calibrate_padscan.py margin --cal STATS_DIR [...] [--margin 1.1]   # padlocal.MARGIN_Q

``stats`` runs the diagnosis on every clean recording (key effect None or ``no_effect``) of each
corpus (``mars-lander corpus`` / ``corpus.generate``) only as far as the pad scan needs: up to the
located mismatches (``Diagnoser._locate_only``, force scan on, the pad scan itself off), then the
pad scan's own statistic unconditionally - its element templates (padforce.templates, 192
simulations) and its pose-only scan (padforce.scan on ``DETECT_CHANNELS``) - whether or not the
shipped diagnosis would run it there. Per recording ``STATS_DIR/pad_<corpus>_s<seed>_<rec>.json``:
the pose |Z| per pad, its max, the best pad's box (s after touchdown), the body rival's |Z|
(padforce.body_rival), whether the other detectors already hold a corroborated mismatch
(``others_located``) and whether the shipped diagnosis runs the pad scan at all (``pad_scan_runs``),
the CPU time. Resumable (a recording whose file exists is skipped; files are written whole), with a
progress bar on stderr. ``--statistic-only`` skips the other detectors (their fields None): the same
statistic for ~11 s less CPU per recording (38 s instead of 49 on seed 117 rec_006, load 5). ``--affected``
takes every recording (the detections of effects: their files must never go into ``fit``).

``fit`` - the protocol, fixed before any statistic of session 12 was seen (docs/diagnose.md, "Pad
scan threshold, session 12"), with one amendment after the fifth (below): the recording's
statistic is M = max over pads of the pose |Z|; on the n clean recordings of --cal only on which
the shipped diagnosis runs the pad scan (``pad_scan_runs``: no other detector located a mismatch;
the amendment - seed 121 rec_004 read 48.7 on a recording another detector had already located,
where the pad scan never runs and cannot alarm),
    T = max(margin x max_i M_i,  q_95(Q_{1-alpha})),
Q_{1-alpha} the 1 - alpha quantile of a Frechet law (a Gumbel fitted to log M by the method of
moments: the maximum of many correlated box statistics, heavy-tailed on clean recordings), and
q_95 its one-sided 95 % upper confidence bound by a parametric bootstrap (2000 resamples of n from
the fitted law, refitted; seed 0). alpha is the target per-recording false-alarm rate (default
1 %), margin 1.1 (the session 6 protocol of calibrate_scan.py). It prints the calibration maxima,
the fit, a quantile-quantile check, leave-one-out false alarms, and - with --held-out - the false
alarms on the held-out clean recordings at T with the exact one-sided 95 % (Clopper-Pearson) upper
bound on the per-recording rate. ``--threshold T`` scores the held-out set at a given T instead
(e.g. the shipped one).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

CLEAN = (None, "no_effect")


def _entries(corpus: Path, only: set[str] | None, affected: bool = False) -> list[dict[str, Any]]:
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    out = []
    for e in key["recordings"]:
        if (affected or e["effect"] in CLEAN) and (only is None or Path(e["bag"]).name in only):
            out.append({**e, "seed": key["seed"]})
    return out


def stat_file(out: Path, corpus: Path, e: dict[str, Any]) -> Path:
    """The stats file of recording ``e`` (a key entry with its corpus' seed) of ``corpus``."""
    return out / f"pad_{corpus.name}_s{e['seed']}_{Path(e['bag']).name}.json"


def _statistic_only() -> Any:
    """A Diagnoser whose other detectors (window score, box scan, force scan) find nothing: the fit
    stops after its model uncertainty, all the pad scan's statistic needs (``--statistic-only``)."""
    from mars_lander_sim.diagnose.fitting import Diagnoser

    class _Only(Diagnoser):
        def _locate(self, res: Any) -> list[Any]:
            return []

        def _scan(self, res: Any) -> list[Any]:
            return []

    d = _Only()
    d.force_scan = False  # type: ignore[attr-defined]
    return d


def pad_stat(bag: Path, statistic_only: bool = False) -> dict[str, Any]:
    """The pad scan's statistic of one recording (module doc, ``stats``): pose |Z| per pad etc. With
    ``statistic_only`` the other detectors are not run (``others_located``, ``pad_scan_runs`` and
    ``z_body`` are None): the same statistic, ~11 s less CPU."""
    from mars_lander_sim.diagnose import padforce as pf
    from mars_lander_sim.diagnose.fitting import Diagnoser
    from mars_lander_sim.diagnose.locate import corroborated

    c0 = time.process_time()
    d: Any = _statistic_only() if statistic_only else Diagnoser()
    d._locate_only = True
    # the pad scan is run below on every recording, whether the diagnosis would run it or not
    d.pad_scan = False
    d.fit(bag)
    found = d.mismatches_ if d.mismatches_ else d.weak_mismatches_
    only_force = bool(found) and all(getattr(m, "source", "") == "force" for m in found)
    others = bool(corroborated(found, d.threshold))
    chans = tuple(c for c in pf.DETECT_CHANNELS if c in d.residuals_before_)
    tm = pf.templates(d)
    hp = pf.scan(tm, channels=chans)
    t_td = float(d.alignment_.t_touch_rec)
    body = getattr(d, "force_templates_", None)
    zb = pf.body_rival(body, t_td, channels=chans) if body is not None else None
    return {"bag": str(bag), "z_per_pad": {str(k): v for k, v in hp.z.items()}, "z_max": hp.z_max,
            "best_pad": hp.leg, "box_after_touchdown_s": [hp.t0 - t_td, hp.t0 - t_td + hp.length],
            "z_body": zb, "others_located": None if statistic_only else others,
            "pad_scan_runs": None if statistic_only else (not others) or only_force,
            "verdict_others": d.verdict_, "channels": list(chans), "cpu_s": time.process_time() - c0}


def cmd_stats(dirs: list[str], out: str, only: str | None, statistic_only: bool = False, affected: bool = False) -> None:
    from tqdm import tqdm

    od = Path(out)
    od.mkdir(parents=True, exist_ok=True)
    sel = None if not only else set(only.split(","))
    todo = [(Path(dd), e) for dd in dirs for e in _entries(Path(dd), sel, affected)]
    bar = tqdm(todo, desc="pad-scan stats", unit="rec", file=sys.stderr)
    for corpus, e in bar:
        p = stat_file(od, corpus, e)
        if p.exists():
            continue
        bar.set_postfix_str(f"{corpus.name}/{Path(e['bag']).name}")
        s = pad_stat(corpus / e["bag"], statistic_only)
        s.update({"corpus": str(corpus), "seed": e["seed"], "rec": Path(e["bag"]).name, "effect": e["effect"]})
        tmp = p.with_suffix(".tmp")
        tmp.write_text(json.dumps(s, indent=1, allow_nan=False))
        os.replace(tmp, p)
        tqdm.write(f"{p.name}: z_max {s['z_max']:.2f} (pad {s['best_pad']}), runs {s['pad_scan_runs']}, "
                   f"{s['cpu_s']:.0f} s CPU", file=sys.stderr)


def load(dirs: list[str]) -> list[dict[str, Any]]:
    """Every stats file of the directories, sorted by name."""
    return [json.loads(p.read_text()) for dd in dirs for p in sorted(Path(dd).glob("pad_*.json"))]


def frechet_fit(M: np.ndarray) -> tuple[float, float]:
    """(mu, beta) of a Gumbel fitted to log M by the method of moments (M > 0): beta = s sqrt(6) / pi,
    mu = mean - 0.5772 beta (s the sample standard deviation of log M)."""
    L = np.log(np.asarray(M, dtype=float))
    beta = float(L.std(ddof=1)) * math.sqrt(6.0) / math.pi
    return float(L.mean()) - 0.5772 * beta, beta


def frechet_quantile(mu: float, beta: float, p: float) -> float:
    """The p quantile exp(mu - beta ln(-ln p)) of the Frechet law of ``frechet_fit``."""
    return float(math.exp(mu - beta * math.log(-math.log(p))))


def frechet_sf(mu: float, beta: float, x: float) -> float:
    """P(M > x) under that law: 1 - exp(-exp(-(ln x - mu) / beta))."""
    return float(-math.expm1(-math.exp(-(math.log(x) - mu) / beta)))


def quantile_upper(M: np.ndarray, p: float, conf: float = 0.95, n_boot: int = 2000, seed: int = 0) -> float:
    """One-sided ``conf`` upper bound of the p quantile of ``frechet_fit(M)`` by a parametric
    bootstrap: n_boot samples of len(M) from the fitted law, each refitted by moments."""
    mu, beta = frechet_fit(M)
    rng = np.random.default_rng(seed)
    G = mu - beta * np.log(-np.log(rng.uniform(size=(n_boot, len(M)))))          # log M ~ Gumbel(mu, beta)
    b = G.std(axis=1, ddof=1) * math.sqrt(6.0) / math.pi
    m = G.mean(axis=1) - 0.5772 * b
    q = np.exp(m - b * math.log(-math.log(p)))
    return float(np.quantile(q, conf))


def threshold(M: np.ndarray, alpha: float, margin: float) -> tuple[float, dict[str, float]]:
    """The protocol's threshold (module doc) from the calibration maxima M, and its parts."""
    mu, beta = frechet_fit(M)
    parts = {"n": float(len(M)), "max": float(M.max()), "margin_x_max": margin * float(M.max()), "mu": mu,
             "beta": beta, "q": frechet_quantile(mu, beta, 1.0 - alpha), "q_upper95": quantile_upper(M, 1.0 - alpha)}
    return max(parts["margin_x_max"], parts["q_upper95"]), parts


def cp_upper(k: int, n: int, conf: float = 0.95) -> float:
    """Exact one-sided ``conf`` (Clopper-Pearson) upper bound on a rate with k events in n trials."""
    from scipy.stats import beta as B

    return 1.0 if k >= n else float(B.ppf(conf, k + 1, n - k))


def _name(s: dict[str, Any]) -> str:
    return f"s{s['seed']}/{s['rec']}"


def cmd_fit(a: argparse.Namespace) -> None:
    allc = load(a.cal)
    if any(s["effect"] not in CLEAN for s in allc):
        sys.exit("the calibration set holds affected recordings (stats --affected): clean ones only")
    if any(s["pad_scan_runs"] is None for s in allc):
        sys.exit("the calibration set needs the other detectors' result (stats without --statistic-only)")
    cal = [s for s in allc if s["pad_scan_runs"]]  # the population the pad scan can alarm on
    print(f"{len(allc)} clean calibration recordings; the shipped diagnosis runs the pad scan on {len(cal)}; "
          "the others (another detector already located a mismatch there, the pad scan cannot change it): "
          + (", ".join(f"{_name(s)} ({s['z_max']:.2f})" for s in allc if not s["pad_scan_runs"]) or "none"))
    names = {_name(s) for s in cal}
    if len(cal) < 10:
        sys.exit(f"{len(cal)} calibration recordings: too few to calibrate")
    M = np.array([s["z_max"] for s in cal])
    T, parts = threshold(M, a.alpha, a.margin)
    print(f"calibration: {len(cal)} clean recordings (seeds {sorted({s['seed'] for s in cal})}); pose max |Z|: "
          f"min {M.min():.2f}, median {np.median(M):.2f}, max {M.max():.2f}")
    print("  sorted: " + " ".join(f"{x:.2f}" for x in np.sort(M)))
    print(f"  Frechet (Gumbel on log M, moments): mu {parts['mu']:.4f}, beta {parts['beta']:.4f}; "
          f"Q_{1 - a.alpha:g} = {parts['q']:.2f}, its 95 % upper bound {parts['q_upper95']:.2f}; "
          f"{a.margin} x max = {parts['margin_x_max']:.2f}")
    pp = (np.arange(1, len(M) + 1) - 0.44) / (len(M) + 0.12)  # Gringorten plotting positions
    print("  quantile check (plotting position: observed / fitted): " + ", ".join(
        f"{pp[i]:.3f}: {x:.2f}/{frechet_quantile(parts['mu'], parts['beta'], pp[i]):.2f}"
        for i, x in enumerate(np.sort(M)) if i in (len(M) // 2, int(0.9 * len(M)), len(M) - 2, len(M) - 1)))
    loo = [_name(cal[i]) for i in range(len(cal)) if M[i] > threshold(np.delete(M, i), a.alpha, a.margin)[0]]
    print(f"THRESHOLD = {T:.2f} (alpha {a.alpha}, margin {a.margin}); model false-alarm rate there "
          f"{frechet_sf(parts['mu'], parts['beta'], T):.2e}; leave-one-out over it {len(loo)} of {len(cal)} {loo}")
    if not a.held_out:
        return
    T_h = a.threshold if a.threshold is not None else T
    H = [s for s in load(a.held_out) if s["effect"] in CLEAN]
    dup = [_name(s) for s in H if _name(s) in names]
    if dup:
        sys.exit(f"held-out recordings also in the calibration set: {dup}")
    # a false alarm of the pad scan: over T where the shipped diagnosis runs it; where that is unknown
    # (stats --statistic-only) it is counted as one (rerun stats without the flag on those recordings)
    over = [s for s in H if s["z_max"] > T_h]
    fa = [s for s in over if s["pad_scan_runs"] is not False]
    runs_h = [s for s in H if s["pad_scan_runs"] is not False]
    Mh = np.array([s["z_max"] for s in runs_h])
    print(f"held out: {len(H)} clean recordings (seeds {sorted({s['seed'] for s in H})}); the pad scan runs on "
          f"{len(runs_h)} (or is not known not to: {sum(s['pad_scan_runs'] is None for s in H)}); their pose max |Z| "
          f"median {np.median(Mh):.2f}, max {Mh.max():.2f}; at T = {T_h:.2f}: false alarms {len(fa)} of {len(runs_h)} "
          f"(one-sided 95 % bound {100 * cp_upper(len(fa), len(runs_h)):.1f} % per recording; unknown whether it runs: "
          f"{[_name(s) for s in fa if s['pad_scan_runs'] is None]}); over T where another detector had located: "
          f"{len(over) - len(fa)}")
    for s in sorted(H, key=lambda s: -s["z_max"])[:6]:
        print(f"  {_name(s)}: {s['z_max']:.2f} pad {s['best_pad']} runs {s['pad_scan_runs']}"
              f"{'  OVER' if s['z_max'] > T_h else ''}")


def cmd_margin(a: argparse.Namespace) -> None:
    """padlocal.MARGIN_Q: on the clean recordings of the stats files (one per recording; the pose |Z| per
    pad and the body rival's), the margin m = q_best - max(q of every other pad, q_body), q the chi^2_2 of
    each |Z| (padlocal._q_from_z), where no other detector located a mismatch (the model's own pose
    structure; ``others_located`` True excluded: those are located mismatches of the model itself);
    MARGIN_Q = margin x max m (session 15: docs/diagnose.md, "Late pad-local forces, session 15")."""
    from mars_lander_sim.diagnose.padlocal import _q_from_z

    by: dict[str, dict[str, Any]] = {}
    for st in load(a.cal):
        if st["effect"] in CLEAN and st.get("z_per_pad") and (by.get(_name(st)) is None or st.get("others_located") is not None):
            by[_name(st)] = st
    ms, excl = [], []
    for nm, st in sorted(by.items()):
        q = {k: _q_from_z(z) for k, z in st["z_per_pad"].items()}
        best = max(q, key=lambda k: q[k])
        qb = _q_from_z(st["z_body"]) if st.get("z_body") is not None else 0.0
        m = q[best] - max([v for k, v in q.items() if k != best] + [qb])
        (excl if st.get("others_located") else ms).append((m, nm, best))
    M = np.array([m for m, _, _ in ms])
    print(f"{len(ms)} clean recordings (another detector located {len(excl)}: "
          + ", ".join(f"{nm} pad {b} m {m:.1f}" for m, nm, b in excl) + ")")
    print("  sorted margins (2 ln LR): " + " ".join(f"{x:.1f}" for x in np.sort(M)))
    print(f"MARGIN_Q = {a.margin} x max = {a.margin * M.max():.1f} (max {M.max():.1f}, {max(ms)[1]})")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("stats")
    p.add_argument("dirs", nargs="+")
    p.add_argument("--out", required=True)
    p.add_argument("--only", default=None, help="comma-separated recording names (rec_006,...)")
    p.add_argument("--statistic-only", action="store_true",
                   help="skip the other detectors (window score, box scan, force scan): the statistic alone")
    p.add_argument("--affected", action="store_true",
                   help="every recording, not only the clean ones (the detections' side; never for fit)")
    p = sub.add_parser("fit")
    p.add_argument("--cal", nargs="+", required=True)
    p.add_argument("--held-out", nargs="*", default=[])
    p.add_argument("--alpha", type=float, default=0.01, help="target per-recording false-alarm rate")
    p.add_argument("--margin", type=float, default=1.1)
    p.add_argument("--threshold", type=float, default=None, help="score the held-out set at this T instead")
    p = sub.add_parser("margin")
    p.add_argument("--cal", nargs="+", required=True)
    p.add_argument("--margin", type=float, default=1.1)
    a = ap.parse_args(argv)
    if a.cmd == "margin":
        cmd_margin(a)
    elif a.cmd == "stats":
        cmd_stats(a.dirs, a.out, a.only, a.statistic_only, a.affected)
    else:
        cmd_fit(a)


if __name__ == "__main__":
    main(sys.argv[1:])

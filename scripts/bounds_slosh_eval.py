"""Check 8 (bounds.py) and the slosh fit (issue 16, session 13): fit once, decide with and without.

    python scripts/bounds_slosh_eval.py fit CORPUS CACHE OUT [I,J,...]   # full diagnosis; the fit pickled in CACHE
    python scripts/bounds_slosh_eval.py decide CORPUS CACHE OUT [--without-bounds]  # re-decide every pickle
    python scripts/bounds_slosh_eval.py table CORPUS OUT [OUT2 ...]      # verdict, top, error per recording
    python scripts/bounds_slosh_eval.py slosh CORPUS CACHE I             # a slosh fit against its truth

CORPUS is a directory of `mars-lander corpus` (bags/, key.yaml). ``fit`` runs ``Diagnoser.fit`` with
the decision deferred, pickles the fitted Diagnoser (CACHE/rec_XXX.pkl), then decides (decide.decide,
the code on PYTHONPATH) and writes the verdict JSON (OUT/rec_XXX.json, with the benchmark's score
row under ``_eval``). ``decide`` re-decides the pickles (the fit stage is not re-run: what changes
is decide.py and what it calls); ``--without-bounds`` skips check 8 (bounds.bound_check returns
ok), i.e. the decision as it was before session 13. ``table`` prints the benchmark's summary
(benchmark.summarise of the score rows present) per OUT, then per recording the key's answer, each
OUT's verdict, top candidate and parameter error. ``slosh`` evaluates the pickled
fit's propellant_slosh against the key's pendulum: chi^2 (diagonal, and joint where the floor
hides the mismatch) at the fit, at the truth's mode (m_s, f_s, the pendulum's zeta 0.08 and hinge
h_s 0.25 m), and a frequency profile (m_s solved linearly at each f_s, zeta and h_s at the
truth's and at the fit's values), to tell a search fault (a lower chi^2 the fit did not reach)
from a form or noise limit. Runs already in OUT are skipped. Test effects on PYTHONPATH (test/).
"""
from __future__ import annotations

import json
import pickle
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml


def _key(corpus: Path) -> list[dict[str, Any]]:
    return yaml.safe_load((corpus / "key.yaml").read_text())["recordings"]


def _write(d: Any, e: dict[str, Any], p: Path, extra: dict[str, Any]) -> None:
    from mars_lander_sim.diagnose.benchmark import score_one

    v = d.to_dict()
    row = score_one(e, d, None, float(extra.get("cpu_s", 0.0)))
    v["_eval"] = {**extra, "score": row}
    p.write_text(json.dumps(v, indent=1, allow_nan=False, default=str))
    print(Path(e["bag"]).name, e["answer"], "->", row["verdict"], "top", row["top"],
          "err", row.get("param_error"), "cpu %.0f s" % extra.get("cpu_s", 0.0), flush=True)


def fit(corpus: Path, cache: Path, out: Path, which: str | None) -> None:
    from mars_lander_sim.diagnose import decide
    from mars_lander_sim.diagnose.fitting import Diagnoser

    cache.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    key = _key(corpus)
    for i in ([int(x) for x in which.split(",")] if which else range(len(key))):
        e = key[i]
        name = Path(e["bag"]).name
        if (out / f"{name}.json").exists():
            continue
        c = time.process_time()
        d = Diagnoser()
        d._decide = lambda: None  # type: ignore[method-assign]  # deferred: pickled before
        d.fit(corpus / e["bag"])
        del d._decide
        if d.mismatches_:  # else the verdict is "none", nothing to decide
            (cache / f"{name}.pkl").write_bytes(pickle.dumps(d))
            decide.decide(d)
        _write(d, e, out / f"{name}.json", {"cpu_s": time.process_time() - c})


def redecide(corpus: Path, cache: Path, out: Path, without_bounds: bool) -> None:
    from mars_lander_sim.diagnose import decide

    out.mkdir(parents=True, exist_ok=True)
    if without_bounds:
        def skipped(d: Any, best: dict[str, Any], cls: Any, lin: Any = None) -> dict[str, Any]:
            return {"ok": True, "at_bound": [], "skipped": True}

        decide.bound_check = skipped
    for e in _key(corpus):
        name = Path(e["bag"]).name
        p = cache / f"{name}.pkl"
        if not p.exists() or (out / f"{name}.json").exists():
            continue
        d = pickle.loads(p.read_bytes())
        c = time.process_time()
        decide.decide(d)
        _write(d, e, out / f"{name}.json", {"cpu_s_decide": time.process_time() - c, "without_bounds": without_bounds})


def table(corpus: Path, outs: list[Path]) -> None:
    from mars_lander_sim.diagnose.benchmark import summarise

    for o in outs:  # the benchmark's summary over the recordings present in each OUT
        rows = [json.loads(p.read_text())["_eval"]["score"] for p in sorted(o.glob("rec_*.json"))]
        sm = summarise(rows) if rows else {}
        print(o, {k: v for k, v in sm.items() if not isinstance(v, (dict, list))})
    for e in _key(corpus):
        name = Path(e["bag"]).name
        cells = []
        for o in outs:
            p = o / f"{name}.json"
            if not p.exists():
                cells.append("-")
                continue
            s = json.loads(p.read_text())["_eval"]["score"]
            err = s.get("param_error")
            cells.append(f"{s['verdict']} (top {s['top']}{'' if err is None else f', {100 * err:.1f} %'})")
        print(f"{name} {e['answer']:22s} " + " | ".join(cells))


def slosh(corpus: Path, cache: Path, i: int) -> None:
    from mars_lander_sim.diagnose.acceptance import JointWhitener
    from mars_lander_sim.diagnose.decide import floor_hides
    from mars_lander_sim.diagnose.grid import frequency_axis

    e = _key(corpus)[i]
    d = pickle.loads((cache / f"{Path(e['bag']).name}.pkl").read_bytes())
    name = "propellant_slosh"
    cls = d.library_[name]
    r = next(x for x in d.ranking_ if x["name"] == name)
    fitp = np.array([r["params"][p.name] for p in cls.params])
    tp = e["params"]
    truth = np.array([tp["m_s"], tp["f_s"], 0.08, 0.25])
    joint = floor_hides(d, d._window_mask())
    jw = JointWhitener(d) if joint else None

    def chi(z: np.ndarray) -> tuple[float, float | None]:
        return float(z @ z), (None if jw is None else float(jw.white(z) @ jw.white(z)))

    print(f"{Path(e['bag']).name}: truth m_s {tp['m_s']:.1f} kg f_s {tp['f_s']:.3f} Hz; fit "
          + ", ".join(f"{p.name} {v:.4g}" for p, v in zip(cls.params, fitp))
          + f"; refined {r.get('refined')} metric {r.get('fit_metric', 'diagonal')}; floor hides: {joint}")
    print("nominal chi2", chi(d._z_nominal), "starts", getattr(d, "starts_", {}).get(name))
    z_fit, z_tr = d._batch_z([(name, fitp), (name, truth)])
    print("at fit", chi(z_fit), " at truth mode", chi(z_tr))
    fs = frequency_axis(cls.params[1], d._record_after_touchdown(), 0.05)
    fs = fs[(fs > 0.9) & (fs < 8.0)]
    for label, base in (("truth zeta/h", truth), ("fit zeta/h", fitp)):
        rows = []
        for f in fs:
            x = base.copy()
            x[1], x[0] = f, 0.0
            xp = x.copy()
            xp[0] = 60.0
            rows += [(name, x), (name, xp)]
        zs = d._batch_z(rows)
        W = jw.white if jw is not None else (lambda v: v)
        prof = []
        for k, f in enumerate(fs):
            z0, z1 = zs[2 * k], zs[2 * k + 1]
            Jm = (z1 - z0) / 60.0
            m = float(np.clip(-(W(Jm) @ W(z0)) / max(float(W(Jm) @ W(Jm)), 1e-300), 0.0, 250.0))
            zl = W(z0 + Jm * m)
            prof.append((f, m, float(zl @ zl)))
        print(label + " (f_s Hz, m_s kg, chi2 " + ("joint" if jw is not None else "diagonal") + " linearised in m_s):")
        print("  " + "  ".join(f"{f:.2f}:{m:.0f}:{c:.0f}" for f, m, c in prof))


if __name__ == "__main__":
    a = sys.argv[1:]
    if len(a) < 3 or a[0] not in ("fit", "decide", "table", "slosh"):
        sys.exit(__doc__)
    if a[0] == "fit":
        fit(Path(a[1]), Path(a[2]), Path(a[3]), a[4] if len(a) > 4 else None)
    elif a[0] == "decide":
        redecide(Path(a[1]), Path(a[2]), Path(a[3]), "--without-bounds" in a)
    elif a[0] == "table":
        table(Path(a[1]), [Path(x) for x in a[2:]])
    else:
        slosh(Path(a[1]), Path(a[2]), int(a[3]))

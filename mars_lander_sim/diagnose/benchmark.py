"""Blind benchmark: make a concealed-effect corpus, diagnose every bag without the key, score.

Scores (docs/diagnose.md): named-first rate over the affected recordings (the top-ranked
candidate is the key's answer and the verdict names it), false alarms among the clean ones
(any verdict other than "none"), median relative error of the key's scored quantities (linear
combinations of the answer's parameters, by default its primary ones)
||q_fit - q_true|| / ||q_true|| over correctly named cases, median reduction of the
residual RMS on the mismatching signals, and the onset error |onset - key onset| (s), for the
reported onset (the named term's, onset.py, when one is named) and for the onset located from
the residual alone. With an ``out_dir`` each verdict is kept as ``verdicts/rec_XXX.json``.
"""
from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mars_lander_sim.diagnose.corpus import generate, work_weighted_speed
from mars_lander_sim.diagnose.decide import ALTERNATIVE_RATIO
from mars_lander_sim.diagnose.fitting import Diagnoser
from mars_lander_sim.diagnose.locate import legs_involved
from mars_lander_sim.common.errors import LanderError

TARGETS = {"named_first": 0.85, "false_alarms": 1, "param_error": 0.20, "residual_reduction": 0.50, "onset_s": 0.020}


def score_one(entry: dict[str, Any], d: Diagnoser | None, error: str | None, seconds: float) -> dict[str, Any]:
    """One row of the benchmark table."""
    row: dict[str, Any] = {"bag": entry["bag"], "answer": entry["answer"], "seconds": seconds, "error": error}
    if d is None:
        row.update(verdict="error", top=None, named_first=False)
        return row
    top = d.ranking_[0]["name"] if d.ranking_ else None
    verdict = d.best_["name"] if d.verdict_ == "named" else d.verdict_  # type: ignore[index]
    row.update(verdict=verdict, top=top, named_first=(verdict == entry["answer"]),
               alternatives=list(d.alternatives_) if d.verdict_ == "named" else [],
               ambiguous=list(getattr(d, "ambiguous_", [])))
    if entry["answer"] != "none":
        scored = entry.get("scored") or {p: {p: 1.0} for p in entry.get("primary") or []}
        if verdict == entry["answer"] and scored:
            old = scored
            scored = crush_scored(entry, d, scored)
            row["param_error"] = _rel_error(entry, d.best_, scored)  # type: ignore[arg-type]
            if scored is not old:  # the key's own definition (F at 1 m/s), kept beside it
                row["param_error_key"] = _rel_error(entry, d.best_, old)  # type: ignore[arg-type]
                row["crush_speed"] = next(iter(scored.values()))["c_v"]
        row["residual_reduction"] = d.residual_reduction()
        if d.onset_ is not None and entry.get("onset_recording_s") is not None:
            row["onset_error_s"] = float(abs(d.onset_ - entry["onset_recording_s"]))
            row["onset_located_error_s"] = float(abs(d.onset_located_ - entry["onset_recording_s"]))
        if entry.get("leg") is not None:
            legs = legs_involved(d.mismatches_)
            row["leg_first"] = bool(legs) and legs[0] == entry["leg"]
        if verdict == entry["answer"] and d.best_ is not None:
            row.update(coverage_rows(entry, d.best_, scored))
        if entry["answer"] == "unexplained":
            sp = d.sparse_ or {}
            row["proposal"] = sp.get("status") == "proposed"
            row["proposal_share"] = sp.get("share_out_of_sample")
    return row


def _rel_error(entry: dict[str, Any], best: dict[str, Any], scored: dict[str, dict[str, float]]) -> float:
    """||q_fit - q_true|| / ||q_true|| over the scored quantities q = sum c_p theta_p."""
    true = np.array([sum(c * entry["answer_params"][p] for p, c in q.items()) for q in scored.values()])
    fit = np.array([sum(c * best["params"][p] for p, c in q.items()) for q in scored.values()])
    return float(np.linalg.norm(fit - true) / max(float(np.linalg.norm(true)), 1e-12))


def crush_speed(d: Any, legs: list[int]) -> float | None:
    """Work-weighted stroke speed v_w (m/s, corpus.work_weighted_speed) of the named model's
    predicted strokes on ``legs`` after touchdown, for keys written before the corpus stored the
    truth's own (``crush_speed_mps``); None without strokes. The prediction is noiseless (the
    verdict reproduces the recorded strokes to within their noise)."""
    pred = getattr(d, "best_pred_", None) or {}
    if "strokes" not in pred:
        return None
    t, S = pred["strokes"]
    return work_weighted_speed(t, S, float(d.alignment_.t_touch_rec - d.alignment_.offset), legs)


def crush_scored(entry: dict[str, Any], d: Any, scored: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    """The scored quantity of a strut friction whose form differs from the truth's: the key's
    F(1 m/s) = F_c + c_v replaced by the mean friction force over the crush, F_c + c_v v_w
    (v_w the key's ``crush_speed_mps``, the truth's own on the answer's leg or all four; for older
    keys :func:`crush_speed` of the named model): 1 m/s is not a speed these struts crush
    at (v_w 0.2-0.8 m/s, measured), and there a Coulomb + viscous fit trades F_c against c_v
    along the line F_c + c_v v_w = const, so F(1 m/s) scores the extrapolation, not the friction
    the recording saw. Other keys are returned unchanged (the same object)."""
    if set(scored) != {"F_at_1mps"}:
        return scored
    v_w = entry.get("crush_speed_mps")  # the truth's own, from its noiseless strokes (corpus.py)
    if v_w is None:
        v_w = crush_speed(d, [int(entry["leg"])] if entry.get("leg") is not None else [1, 2, 3, 4])
    return scored if v_w is None else {"F_at_crush": {"F_c": 1.0, "c_v": v_w}}


def coverage_rows(entry: dict[str, Any], best: dict[str, Any], scored: dict[str, dict[str, float]]) -> dict[str, Any]:
    """Coverage of the reported 1-sigma intervals against the key, for one correctly named case.

    ``covered``: per scored quantity q = sum c_p theta_p (the key's ``scored``, else its primary
    parameters), |q_fit - q_true| <= sqrt(c^T C c), C the verdict's ``param_cov``; the scored
    quantity is the physically comparable one where the candidate's form differs from the truth's
    (Coulomb + viscous against Stribeck: F(1 m/s), not F_c). ``z``: (q_fit - q_true) / sigma_q.
    ``covered_params``: per parameter of the answer, |theta_fit - theta_true| <= param_std.
    """
    names = list(best["params"])
    C = np.array(best.get("param_cov") or np.full((len(names), len(names)), np.nan), dtype=float)
    cov, zs = [], []
    for q in scored.values():
        c = np.array([q.get(p, 0.0) for p in names])
        sd = float(np.sqrt(max(float(c @ C @ c), 0.0))) if np.all(np.isfinite(C)) else float("nan")
        err = sum(w * best["params"][p] for p, w in q.items()) - sum(w * entry["answer_params"][p] for p, w in q.items())
        if np.isfinite(sd) and sd > 0:
            cov.append(bool(abs(err) <= sd))
            zs.append(float(err / sd))
    per_param = []
    for pname, v in entry["answer_params"].items():
        s = best["param_std"].get(pname)
        if s is not None and np.isfinite(s) and s > 0 and pname in best["params"]:
            per_param.append(bool(abs(best["params"][pname] - v) <= s))
    return {"covered": cov, "z": zs, "covered_params": per_param}


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The benchmark's summary figures."""
    aff = [r for r in rows if r["answer"] != "none"]
    clean = [r for r in rows if r["answer"] == "none"]
    def med(key: str) -> float | None:
        v = [r[key] for r in aff if r.get(key) is not None]
        return float(np.median(v)) if v else None
    onsets = [r["onset_error_s"] for r in aff if r.get("onset_error_s") is not None]
    located = [r["onset_located_error_s"] for r in aff if r.get("onset_located_error_s") is not None]
    return {
        "n": len(rows), "n_affected": len(aff), "n_clean": len(clean),
        "named_first": float(np.mean([r["named_first"] for r in aff])) if aff else None,
        "false_alarms": int(sum(r["verdict"] != "none" for r in clean)),
        "param_error_median": med("param_error"),
        # the key's own scored quantity where the benchmark scores another (crush_scored)
        "param_error_key_median": (float(np.median(pk)) if (pk := [r.get("param_error_key", r["param_error"])
                                                                  for r in aff if r.get("param_error") is not None])
                                   else None),
        "residual_reduction_median": med("residual_reduction"),
        "onset_error_median_s": float(np.median(onsets)) if onsets else None,
        "onset_within_20ms": float(np.mean(np.array(onsets) <= 0.020)) if onsets else None,
        "onset_located_error_median_s": float(np.median(located)) if located else None,
        "onset_located_within_20ms": float(np.mean(np.array(located) <= 0.020)) if located else None,
        "named_with_alternative": int(sum(bool(r.get("alternatives")) for r in aff)),
        "wrong_name": int(sum(r["verdict"] not in ("none", "unexplained", "ambiguous", "error", r["answer"]) for r in aff)),
        # "ambiguous": the answer among the terms the recording could not tell apart, or not
        "ambiguous": int(sum(r["verdict"] == "ambiguous" for r in aff)),
        "ambiguous_with_answer": int(sum(r["verdict"] == "ambiguous" and r["answer"] in r.get("ambiguous", [])
                                         for r in aff)),
        "seconds_per_recording": float(np.mean([r["seconds"] for r in rows])) if rows else None,
        "seconds_median": float(np.median([r["seconds"] for r in rows])) if rows else None,
        "cpu_seconds_median": (float(np.median(cs)) if (cs := [r["cpu_seconds"] for r in rows if "cpu_seconds" in r])
                               else None),
        "onset_within_10ms": float(np.mean(np.array(onsets) <= 0.010)) if onsets else None,
        "coverage_68": (float(np.mean(cv)) if (cv := [c for r in aff for c in r.get("covered", [])]) else None),
        "coverage_68_params": (float(np.mean(cp)) if (cp := [c for r in aff for c in r.get("covered_params", [])])
                               else None),
        "leg_first": (float(np.mean(lg)) if (lg := [r["leg_first"] for r in aff if "leg_first" in r]) else None),
        "per_kind": _per_kind(aff),
    }


def _per_kind(aff: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per expected answer (leg-local answers pooled): named first, verdicts, median parameter error."""
    out: dict[str, dict[str, Any]] = {}
    for r in aff:
        k = r["answer"].rstrip("1234") if r["answer"].startswith("strut_friction_leg") else r["answer"]
        o = out.setdefault(k, {"n": 0, "named_first": 0, "verdicts": {}, "param_errors": [], "covered": [], "z": []})
        o["n"] += 1
        o["covered"] += r.get("covered", [])
        o["z"] += r.get("z", [])
        o["named_first"] += int(r["named_first"])
        v = str(r["verdict"])
        o["verdicts"][v] = o["verdicts"].get(v, 0) + 1
        if r.get("param_error") is not None:
            o["param_errors"].append(r["param_error"])
    for o in out.values():
        pe = o.pop("param_errors")
        o["param_error_median"] = float(np.median(pe)) if pe else None
        cv, z = o.pop("covered"), o.pop("z")
        o["coverage_68"] = float(np.mean(cv)) if cv else None
        o["abs_z_median"] = float(np.median(np.abs(z))) if z else None
    return out


def table(rows: list[dict[str, Any]], summ: dict[str, Any]) -> str:
    """The printed table."""
    def f(v: Any, p: str = ".3g") -> str:
        return "-" if v is None else format(v, p)
    lines = [f"{'bag':14s} {'answer':22s} {'verdict':22s} {'par.err':>8s} {'res.red':>8s} {'onset.err':>9s} {'s':>6s}"]
    for r in rows:
        lines.append(f"{Path(r['bag']).name:14s} {r['answer']:22s} {str(r['verdict']):22s} {f(r.get('param_error')):>8s} "
                     f"{f(r.get('residual_reduction')):>8s} {f(r.get('onset_error_s')):>9s} {r['seconds']:6.1f}")
    s = summ
    lines += ["",
              f"recordings {s['n']} (affected {s['n_affected']}, clean {s['n_clean']})",
              f"named first          {f(s['named_first'], '.1%')}   (issue 16: >= 95 %)",
              f"false alarms         {s['false_alarms']} of {s['n_clean']} clean   (issue 16: 0)",
              f"wrong names          {s['wrong_name']} of {s['n_affected']} affected; named with a near "
              f"alternative (chi^2 within {ALTERNATIVE_RATIO:g}x): {s['named_with_alternative']}; ambiguous "
              f"(near terms not separated out of sample): {s['ambiguous']}, the answer among them in "
              f"{s['ambiguous_with_answer']}",
              f"median param error   {f(s['param_error_median'], '.1%')}   (issue 16: <= 5 %; strut friction scored "
              f"at its crush speed; at the key's 1 m/s: {f(s.get('param_error_key_median'), '.1%')})",
              f"median RMS reduction {f(s['residual_reduction_median'], '.1%')}   (first round: >= 50 %)",
              f"median onset error   {f(None if s['onset_error_median_s'] is None else 1000 * s['onset_error_median_s'], '.1f')} ms"
              f", within 20 ms: {f(s['onset_within_20ms'], '.0%')}   (issue 16: onset within 10 ms)",
              f"  located from the residual alone: median "
              f"{f(None if s.get('onset_located_error_median_s') is None else 1000 * s['onset_located_error_median_s'], '.1f')} ms"
              f", within 20 ms: {f(s.get('onset_located_within_20ms'), '.0%')}",
              f"  reported onset within 10 ms: {f(s.get('onset_within_10ms'), '.0%')}",
              f"coverage of the 1-sigma intervals (correctly named, per scored quantity): {f(s.get('coverage_68'), '.0%')} "
              f"(68 % if honest; per parameter of the answer: {f(s.get('coverage_68_params'), '.0%')})",
              f"right leg first (leg-local effects): {f(s.get('leg_first'), '.0%')}",
              f"time per recording   {f(s['seconds_per_recording'], '.1f')} s wall (median {f(s.get('seconds_median'), '.1f')} s;"
              f" CPU median {f(s.get('cpu_seconds_median'), '.1f')} s)",
              "", "per kind (answer: named first / n; verdicts; median parameter error; 1-sigma coverage of the "
              "scored quantity, median |error| / sigma)"]
    for k, o in sorted(s.get("per_kind", {}).items()):
        vv = ", ".join(f"{v} {c}" for v, c in sorted(o["verdicts"].items()))
        lines.append(f"  {k:22s} {o['named_first']}/{o['n']}  ({vv}); {f(o['param_error_median'], '.1%')}; "
                     f"coverage {f(o.get('coverage_68'), '.0%')}, median |z| {f(o.get('abs_z_median'), '.2g')}")
    return "\n".join(lines)


def run_benchmark(n: int, seed: int, out_dir: str | Path | None = None, diagnoser_kwargs: dict[str, Any] | None = None,
                  progress: Any = None, effects: list[Any] | None = None,
                  profile: Any = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Generate (effects: truth classes of the rotation, default the library's; profile: a
    RecordingProfile, default the drop rig), diagnose blind (the diagnoser sees only the bag
    path), score."""
    tmp = None
    if out_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="mars-lander-bench-")
        out_dir = tmp.name
    t0 = time.perf_counter()
    from mars_lander_sim.diagnose.profiles import DROP_RIG

    key_path = generate(n, seed, out_dir, effects=effects, profile=profile or DROP_RIG)
    t_gen = time.perf_counter() - t0
    key = yaml.safe_load(key_path.read_text())
    rows = []
    for entry in key["recordings"]:
        bag = Path(out_dir) / entry["bag"]
        t1, c1 = time.perf_counter(), time.process_time()
        d: Diagnoser | None = None
        err = None
        try:
            d = Diagnoser(**(diagnoser_kwargs or {})).fit(bag)
        except LanderError as e:
            err = str(e)
        if d is not None and tmp is None:  # keep each verdict beside the corpus, for inspection
            vdir = Path(out_dir) / "verdicts"
            vdir.mkdir(exist_ok=True)
            (vdir / f"{Path(entry['bag']).name}.json").write_text(json.dumps(d.to_dict(), indent=1, allow_nan=False))
        rows.append(score_one(entry, d, err, time.perf_counter() - t1))
        rows[-1]["cpu_seconds"] = time.process_time() - c1
        if progress is not None:
            progress(rows[-1])
    summ = summarise(rows)
    summ["corpus_seconds"] = t_gen
    if tmp is not None:
        tmp.cleanup()
    return rows, summ

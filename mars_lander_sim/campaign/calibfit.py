"""Statistics of a calibration directory (issue 14, docs/fidelity.md): per candidate and per
reading of the criteria, the paper's targets, a likelihood, and for the continuous design a
Gaussian-process emulator with Sobol sensitivity indices.

Statistical model of each target (the thrusters-on arm; the off arm is never used here):
- a rate (overturning, other failure, H_min < 200 mm) with k of our n samples against the
  paper's count k_p of n_p = 1500: our rate is uncertain, Beta(k + 1/2, n - k + 1/2) (Jeffreys),
  and the paper's count is binomial given the rate, so the predictive probability of the
  paper's count is beta-binomial: log L = log BetaBinom(k_p; n_p, k + 1/2, n - k + 1/2);
- a median (L_min, alpha_Emax, D_Smax, A_max, psi of Fig. 16) against the paper's:
  Gaussian, variance = s^2 (1 + n / n_p) + (delta m_p)^2, s^2 our percentile-bootstrap variance
  (the paper's own median has about s^2 n / n_p) and delta = 10 % a model discrepancy, the
  paper's own validation accuracy (Section 5: "average relative error of 10 %");
- Table 4 (drop tests, 2 deterministic landings): H_M against 868 mm with sigma 2 % and the
  mean stroke against 26.7 mm with sigma 10.5 % (the paper's relative stroke error).
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from mars_lander_sim.campaign.calibrate import Design, load_candidate

N_PAPER = 1500
DISCREPANCY = 0.10
PAPER_ON = {"overturning": 0.050, "other": 0.005, "stable": 0.945, "h_below_200": 0.006,
            "L_min": 852.2, "alpha_Emax": 3.86, "D_Smax": 14.6, "A_max": 43.7, "psi": 1.50}
PAPER_OFF = {"overturning": 0.089, "other": 0.004, "stable": 0.907,
             "L_min": 838.9, "alpha_Emax": 3.87, "D_Smax": 14.8, "A_max": 44.3, "psi": 1.63}
TABLE4 = {"H_M": (2.17 / 0.0025, 0.02), "stroke": (2.80 / 0.105, 0.105)}  # mm, relative sigma
RATES = ("overturning", "other", "h_below_200")
MEDIANS = ("L_min", "alpha_Emax", "D_Smax", "A_max", "psi")


class _Crit:
    """Thresholds of Section 6.1 (config/lander.yaml criteria) with one reading set."""

    def __init__(self, base: Any, nozzle: bool) -> None:
        for k in ("l_min", "h_min", "alpha_e_max_deg", "d_s_max", "a_max", "psi_deg"):
            setattr(self, k, getattr(base, k))
        self.nozzle_counts_as_failure = nozzle


def post_combos(design: Design) -> list[dict[str, Any]]:
    """Every combination of the post-processed readings."""
    pr = design.post_readings
    return [dict(psi_plane=a, h_min_window=b, a_max_kind=c, nozzle_counts_as_failure=d)
            for a, b, c, d in itertools.product(pr.psi_plane, pr.h_min_window, pr.a_max_kind,
                                                pr.nozzle_counts_as_failure)]


def outcomes(cols: dict[str, np.ndarray], combo: dict[str, Any], crit: Any) -> dict[str, np.ndarray]:
    """Observations (display units: mm, deg, m/s^2) and failure kind of each sample under one
    set of readings; diverged samples are dropped."""
    from mars_lander_sim.core.criteria import h_min_key, verdict

    ok = cols["diverged"] == 0
    psi = cols[f"psi_{combo['psi_plane']}"][ok]
    h = cols[h_min_key(combo["h_min_window"])][ok]
    a = cols[f"a_max_{combo['a_max_kind']}"][ok]
    c = _Crit(crit, combo["nozzle_counts_as_failure"])
    fail = verdict(cols["l_min"][ok], h, cols["alpha_e_max"][ok], cols["d_s_max"][ok], a, psi,
                   cols["tipped"][ok] > 0, c)
    return {"failure": fail, "L_min": cols["l_min"][ok] * 1e3, "H_min": h * 1e3,
            "alpha_Emax": np.degrees(cols["alpha_e_max"][ok]), "D_Smax": cols["d_s_max"][ok] * 1e3,
            "A_max": a, "psi": np.degrees(psi)}


def summarise(o: dict[str, np.ndarray], rng: np.random.Generator, n_boot: int = 400) -> dict[str, Any]:
    """Rates (with counts), medians with bootstrap standard errors, H_min statements."""
    f = o["failure"]
    n = int(f.size)
    res: dict[str, Any] = {"n": n}
    k_over = int(np.sum(f == "overturning"))
    k_other = int(np.sum((f != "overturning") & (f != "none")))
    k_h = int(np.sum(o["H_min"] < 200.0))
    res["k"] = {"overturning": k_over, "other": k_other, "h_below_200": k_h}
    res["overturning"], res["other"], res["h_below_200"] = k_over / n, k_other / n, k_h / n
    res["stable"] = 1.0 - (k_over + k_other) / n
    res["h_300_500"] = float(np.mean((o["H_min"] >= 300) & (o["H_min"] <= 500)))
    idx = rng.integers(0, n, size=(n_boot, n))
    for m in MEDIANS:
        x = o[m]
        res[m] = float(np.median(x))
        res[m + "_se"] = float(np.std(np.median(x[idx], axis=1)))
    return res


def loglik(s: dict[str, Any], paper: dict[str, float] = PAPER_ON,
           table4: dict[str, float] | None = None) -> dict[str, float]:
    """Log-likelihood terms of one summary against the paper (module docstring)."""
    n = s["n"]
    out: dict[str, float] = {}
    for r in RATES:
        if r not in paper:
            continue
        k = s["k"][r]
        kp = int(round(paper[r] * N_PAPER))
        out[r] = float(stats.betabinom.logpmf(kp, N_PAPER, k + 0.5, n - k + 0.5))
    for m in MEDIANS:
        var = s[m + "_se"] ** 2 * (1.0 + n / N_PAPER) + (DISCREPANCY * paper[m]) ** 2
        out[m] = float(stats.norm.logpdf(paper[m], s[m], np.sqrt(var)))
    if table4:
        for key, (target, rel) in TABLE4.items():
            out["table4_" + key] = float(stats.norm.logpdf(target, table4[key], rel * target))
    out["total"] = float(sum(out.values()))
    out["total_without_table4"] = out["total"] - sum(v for k, v in out.items() if k.startswith("table4_"))
    return out


def table4_numbers(lander_yaml: Path) -> dict[str, float]:
    """Table 4 drop tests with a candidate's lander: mean H_M (min distance of the body frame's
    origin O_m to the plane, mm) and mean final stroke over the 16 struts (mm)."""
    from mars_lander_sim.core.criteria import h_m
    from mars_lander_sim.core.landing import run_landing, setup_landing

    hm, st = [], []
    for name in ("table4-1", "table4-2"):
        spec = setup_landing(name, config_path=str(lander_yaml))
        traj, _ = run_landing(spec)
        hm.append(float(h_m(traj, spec.surface, spec.cfg.mass.com_offset)[0]) * 1e3)
        st.append(float(traj.stroke[0, -1].mean()) * 1e3)
    return {"H_M": float(np.mean(hm)), "stroke": float(np.mean(st))}


def candidate_dirs(out: Path) -> list[tuple[Path, dict[str, Any]]]:
    """(dir, manifest) of every candidate under out."""
    res = []
    for man in sorted(out.glob("*/manifest.json")):
        res.append((man.parent, json.loads(man.read_text())))
    return res


def config_post() -> dict[str, Any]:
    """The criteria readings config/lander.yaml uses (the ones chosen earlier), as a post combo."""
    from mars_lander_sim.core.config import load_lander_config

    c = load_lander_config().criteria
    return dict(psi_plane=c.psi_plane, h_min_window=c.h_min_window, a_max_kind=c.a_max_kind,
                nozzle_counts_as_failure=c.nozzle_counts_as_failure)


def analyse_dir(design: Design, out: str | Path, fixed: dict[str, str] | None = None,
                with_table4: bool = True, post: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every candidate x every post-reading combination (or only `post`, e.g. `config_post()`):
    summary and likelihood (thrusters on); the profile likelihood of each discrete reading
    option; written to DIR/fidelity.json."""
    from mars_lander_sim.core.config import load_lander_config

    outp = Path(out)
    rows: list[dict[str, Any]] = []
    combos = [post] if post is not None else post_combos(design)
    t4cache: dict[str, dict[str, float]] = {}
    for cdir, man in candidate_dirs(outp):
        if fixed and any(man["choice"].get(k) != v for k, v in fixed.items()):
            continue
        cols = load_candidate(cdir, True)
        if cols is None:
            continue
        crit = load_lander_config(cdir / "lander.yaml").criteria
        t4 = None
        if with_table4:
            key = json.dumps(man.get("lander_overrides", {}), sort_keys=True)
            if key not in t4cache:
                t4cache[key] = table4_numbers(cdir / "lander.yaml")
            t4 = t4cache[key]
        for combo in combos:
            rng = np.random.default_rng(14)  # the same bootstrap resamples for every candidate
            s = summarise(outcomes(cols, combo, crit), rng)
            rows.append({"tag": man["tag"], "choice": man["choice"], "values": man["values"],
                         "terrain_seed": man.get("terrain_seed"), "post": combo, "summary": s,
                         "table4": t4, "loglik": loglik(s, PAPER_ON, t4)})
    prof = profile(rows, design)
    best = max(rows, key=lambda r: r["loglik"]["total"]) if rows else None
    paired = {}
    dirs = candidate_dirs(outp)
    for cdir, man in dirs:  # the held-out arm, at the reading set the on arm chose
        mine = [r for r in rows if r["tag"] == man["tag"]]
        off_dir = cdir if load_candidate(cdir, False) is not None else _off_twin(design, man, dirs)
        if mine and off_dir is not None:
            post = max(mine, key=lambda r: r["loglik"]["total"])["post"]
            paired[man["tag"]] = {"post": post, "off_from": off_dir.name, **paired_summary(cdir, post, off_dir=off_dir)}
    emul = {}
    cont = [r for r in rows if r["values"] and r["terrain_seed"] == design.terrain_seed
            and set(r["values"]) == set(design.continuous)]
    for key in sorted({json.dumps(r["choice"], sort_keys=True) for r in cont}):
        grp = [r for r in cont if json.dumps(r["choice"], sort_keys=True) == key]
        post = max(grp, key=lambda r: r["loglik"]["total"])["post"]
        emul[key] = {"post": post, **emulate(grp, design, post)}
    res = {"rows": rows, "profile": prof, "best": best, "paired": paired, "emulator": emul,
           "summary": {"candidates": len({r['tag'] for r in rows}), "best": _short(best),
                       "profile": prof, "paired": {t: _paired_short(v) for t, v in paired.items()},
                       "emulator": {k: {x: v[x] for x in ("post", "best", "best_loglik", "best_pred",
                                                           "region_2ll", "q2", "design_best_loglik")
                                        if x in v} for k, v in emul.items()}}}
    (outp / "fidelity.json").write_text(json.dumps(res, indent=1, default=str))
    return res


def _off_twin(design: Design, man: dict[str, Any], dirs: list[tuple[Path, dict[str, Any]]]) -> Path | None:
    """A candidate whose thrusters-off arm is this one's: the same choice except for readings of
    `design.on_arm_only` (those act only through the thrusters, so the off arm is the same
    landing), same values and field, with an off arm on disk (the one with those readings at
    their first options preferred); None if there is none."""
    def key(choice: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in choice.items() if k not in design.on_arm_only}

    first = {n: next(iter(design.readings[n])) for n in design.on_arm_only if n in man["choice"]}
    hits = [(cdir, m) for cdir, m in dirs
            if key(m["choice"]) == key(man["choice"]) and m["values"] == man["values"]
            and m.get("terrain_seed") == man.get("terrain_seed") and load_candidate(cdir, False) is not None]
    hits.sort(key=lambda h: any(h[1]["choice"].get(n) != o for n, o in first.items()))
    return hits[0][0] if hits else None


def _short(r: dict[str, Any] | None) -> dict[str, Any] | None:
    if r is None:
        return None
    s = r["summary"]
    return {"tag": r["tag"], "post": r["post"], "loglik": round(r["loglik"]["total"], 2),
            **{k: round(s[k], 4) for k in ("stable", "overturning", "other", "h_below_200") + MEDIANS},
            "n": s["n"], "table4": r["table4"]}


def _paired_short(p: dict[str, Any]) -> dict[str, Any]:
    if "arms" not in p:
        return p
    out: dict[str, Any] = {"post": p["post"]}
    for arm, s in p["arms"].items():
        out[arm] = {k: round(s[k], 4) for k in ("n", "stable", "overturning", "other") + MEDIANS}
    out["stable_on_minus_off"] = round(p["mcnemar"]["diff"], 4)
    out["mcnemar"] = {k: p["mcnemar"][k] for k in ("b", "c", "p")}
    out["loglik_off"] = round(p["loglik_off"]["total"], 2)
    return out


def profile(rows: list[dict[str, Any]], design: Design) -> dict[str, dict[str, float]]:
    """Profile log-likelihood of each option of each reading (discrete and post-processed):
    the best total over everything else."""
    res: dict[str, dict[str, float]] = {}
    for name in design.readings:
        res[name] = {}
        res[name + " (without Table 4)"] = {}
        for r in rows:
            opt = r["choice"].get(name)
            res[name][opt] = max(res[name].get(opt, -np.inf), r["loglik"]["total"])
            d = res[name + " (without Table 4)"]
            d[opt] = max(d.get(opt, -np.inf), r["loglik"]["total_without_table4"])
    for name in ("psi_plane", "h_min_window", "a_max_kind", "nozzle_counts_as_failure"):
        res[name] = {}
        for r in rows:
            opt = str(r["post"][name])
            res[name][opt] = max(res[name].get(opt, -np.inf), r["loglik"]["total"])
    return {k: {o: round(v, 2) for o, v in d.items()} for k, d in res.items()}


EMULATED = RATES + MEDIANS


def _gp() -> Any:
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    kern = ConstantKernel(1.0, (1e-3, 1e3)) * Matern(length_scale=0.5, length_scale_bounds=(0.05, 20.0),
                                                     nu=2.5) + WhiteKernel(0.1, (1e-6, 1.0))
    return GaussianProcessRegressor(kern, normalize_y=True, n_restarts_optimizer=2, random_state=14)


def emulate(rows: list[dict[str, Any]], design: Design, post: dict[str, Any],
            n_search: int = 20000, n_sobol: int = 512) -> dict[str, Any]:
    """GP emulator of each target over the continuous design (rows of one discrete reading and
    one post-reading set), leave-one-out Q^2, Sobol indices (SALib) of each target on the
    emulator mean, the emulated likelihood's best point and the region within 2 log-likelihood
    units of it (what each parameter is constrained to)."""
    from SALib.analyze import sobol as sobol_an
    from SALib.sample import sobol as sobol_sa
    from sklearn.base import clone
    from sklearn.model_selection import LeaveOneOut, cross_val_predict

    from mars_lander_sim.campaign.calibrate import lhs

    keys = list(design.continuous)
    lo = np.array([design.continuous[k][0] for k in keys])
    hi = np.array([design.continuous[k][1] for k in keys])
    sel = [r for r in rows if r["post"] == post and set(r["values"]) == set(keys)]
    if len(sel) < 4:
        return {"error": f"{len(sel)} design points (need >= 4)"}
    X = (np.array([[r["values"][k] for k in keys] for r in sel]) - lo) / (hi - lo)
    n = sel[0]["summary"]["n"]
    models, q2 = {}, {}
    for t in EMULATED:
        y = np.array([r["summary"][t] for r in sel])
        gp = _gp().fit(X, y)
        models[t] = gp
        fixed = clone(gp).set_params(kernel=gp.kernel_, optimizer=None)  # LOO at the fitted kernel
        pred = cross_val_predict(fixed, X, y, cv=LeaveOneOut())
        q2[t] = float(1.0 - np.sum((pred - y) ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-300))
    problem = {"num_vars": len(keys), "names": keys, "bounds": [[0.0, 1.0]] * len(keys)}
    xs = sobol_sa.sample(problem, n_sobol, calc_second_order=False, seed=14)
    sens = {}
    for t, gp in models.items():
        si = sobol_an.analyze(problem, gp.predict(xs), calc_second_order=False, seed=14)
        sens[t] = {"S1": dict(zip(keys, np.round(si["S1"], 3).tolist())),
                   "ST": dict(zip(keys, np.round(si["ST"], 3).tolist()))}
    pts = lhs(n_search, {k: (0.0, 1.0) for k in keys}, 15)
    U = np.array([[p[k] for k in keys] for p in pts])
    U = np.vstack([U, X])
    pred = {t: gp.predict(U) for t, gp in models.items()}
    se = {m: float(np.mean([r["summary"][m + "_se"] for r in sel])) for m in MEDIANS}
    t4 = sel[0]["table4"]
    ll = np.zeros(U.shape[0])  # loglik() vectorised over the search points
    for r in RATES:
        k = np.clip(pred[r], 0.0, 1.0) * n
        ll += stats.betabinom.logpmf(int(round(PAPER_ON[r] * N_PAPER)), N_PAPER, k + 0.5, n - k + 0.5)
    for m in MEDIANS:
        sd = np.sqrt(se[m] ** 2 * (1.0 + n / N_PAPER) + (DISCREPANCY * PAPER_ON[m]) ** 2)
        ll += stats.norm.logpdf(PAPER_ON[m], pred[m], sd)
    if t4:
        ll += sum(float(stats.norm.logpdf(tg, t4[key], rel * tg)) for key, (tg, rel) in TABLE4.items())
    ib = int(np.argmax(ll))
    near = U[ll >= ll[ib] - 2.0]
    best = dict(zip(keys, (lo + U[ib] * (hi - lo)).round(4).tolist()))
    region = {k: [round(float(lo[j] + near[:, j].min() * (hi[j] - lo[j])), 3),
                  round(float(lo[j] + near[:, j].max() * (hi[j] - lo[j])), 3)] for j, k in enumerate(keys)}
    return {"keys": keys, "n_points": len(sel), "q2": {k: round(v, 3) for k, v in q2.items()},
            "sobol": sens, "best": best, "best_loglik": round(float(ll[ib]), 2),
            "best_pred": {t: round(float(pred[t][ib]), 4) for t in EMULATED},
            "region_2ll": region, "design_best_loglik": round(max(r["loglik"]["total"] for r in sel), 2)}


def paired_summary(cdir: Path, post: dict[str, Any], crit: Any | None = None,
                   off_dir: Path | None = None) -> dict[str, Any]:
    """Both arms of one candidate under one reading set: rates with Wilson intervals, medians,
    the exact McNemar test of the stable verdicts, and the off arm's likelihood against the
    paper's off numbers (the held-out check), plus what the missing physics would touch.
    `off_dir`: the candidate whose off arm to pair with (default cdir; `_off_twin`)."""
    from mars_lander_sim.campaign.stats import mcnemar_exact, wilson
    from mars_lander_sim.core.config import load_lander_config

    crit = crit or load_lander_config(cdir / "lander.yaml").criteria
    arms: dict[str, Any] = {}
    verdicts = {}
    for name, on in (("on", True), ("off", False)):
        cols = load_candidate(cdir if on or off_dir is None else off_dir, on)
        if cols is None:
            return {"error": f"{cdir}: no {name} arm"}
        o = outcomes(cols, post, crit)
        s = summarise(o, np.random.default_rng(14))
        ok = cols["diverged"] == 0
        s["wilson"] = {r: [round(x, 4) for x in (w.lo, w.hi)] for r, w in
                       (("overturning", wilson(s["k"]["overturning"], s["n"])),
                        ("other", wilson(s["k"]["other"], s["n"])))}
        s["kinds"] = {str(k): int(np.sum(o["failure"] == k)) for k in set(o["failure"].tolist())}
        s["nozzle_below_ground"] = float(np.mean(o["H_min"] < 0.0))
        s["stroke_past_table"] = float(np.mean(o["D_Smax"] > 130.0))
        if "airborne_s" in cols:
            s["airborne_50ms"] = float(np.mean(cols["airborne_s"][ok] >= 0.05))
        for k in ("l_min_body", "l_min_after", "l_min_end"):
            if k in cols:
                s[k] = float(np.median(cols[k][ok])) * 1e3
        arms[name] = s
        verdicts[name] = (cols["sample"][ok], o["failure"] == "none", o["failure"] == "overturning")
    common = np.intersect1d(verdicts["on"][0], verdicts["off"][0])
    pick = {a: np.isin(verdicts[a][0], common) for a in ("on", "off")}
    m = mcnemar_exact(verdicts["on"][1][pick["on"]], verdicts["off"][1][pick["off"]])
    mo = mcnemar_exact(~verdicts["on"][2][pick["on"]], ~verdicts["off"][2][pick["off"]])
    return {"arms": arms, "mcnemar": {"n": m.n, "b": m.b, "c": m.c, "p": m.p_value, "diff": m.diff,
                                      "diff_ci": [m.diff_lo, m.diff_hi]},
            "mcnemar_overturning": {"b": mo.b, "c": mo.c, "p": mo.p_value},
            "loglik_on": loglik(arms["on"], PAPER_ON), "loglik_off": loglik(arms["off"], PAPER_OFF)}


def markdown(res: dict[str, Any], default_post: dict[str, Any] | None = None) -> str:
    """Tables of an analysis (for docs/fidelity.md): candidates at one reading set, the profile
    likelihood, emulators, held-out arms."""
    lines = []
    rows = res["rows"]
    if rows:
        post = default_post or res["best"]["post"]
        lines += [f"Candidates at the criteria readings {post}:", "",
                  "| candidate | n | overturning % | other % | H<200 % | L_min | aE | D_S | A | psi "
                  "| T4 H_M | T4 stroke | logL | logL w/o T4 |", "|" + "---|" * 14]
        for r in rows:
            if r["post"] != post:
                continue
            s, t = r["summary"], r["table4"] or {"H_M": np.nan, "stroke": np.nan}
            lines.append(f"| {r['tag']} | {s['n']} | {100 * s['overturning']:.1f} | {100 * s['other']:.1f} | "
                         f"{100 * s['h_below_200']:.1f} | {s['L_min']:.0f} | {s['alpha_Emax']:.2f} | "
                         f"{s['D_Smax']:.1f} | {s['A_max']:.1f} | {s['psi']:.2f} | {t['H_M']:.0f} | "
                         f"{t['stroke']:.1f} | {r['loglik']['total']:.1f} | "
                         f"{r['loglik']['total_without_table4']:.1f} |")
        lines += ["", "| reading | option: profile log-likelihood |", "|---|---|"]
        for name, d in res["profile"].items():
            lines.append(f"| {name} | " + "; ".join(f"{o}: {v:.1f}" for o, v in d.items()) + " |")
    for key, e in res.get("emulator", {}).items():
        if "sobol" not in e:
            continue
        lines += ["", f"Emulator at {key}, {e['n_points']} points, readings {e['post']}:", "",
                  "| target | LOO Q^2 | " + " | ".join(f"ST {k}" for k in e["keys"]) + " |",
                  "|" + "---|" * (2 + len(e["keys"]))]
        for t, q in e["q2"].items():
            st = e["sobol"][t]["ST"]
            lines.append(f"| {t} | {q:.2f} | " + " | ".join(f"{st[k]:.2f}" for k in e["keys"]) + " |")
        lines += ["", f"best {e['best']} (emulated logL {e['best_loglik']}, best design point "
                  f"{e['design_best_loglik']}); predicted {e['best_pred']}",
                  f"within 2 logL of the best: {e['region_2ll']}"]
    for tag, p in res.get("paired", {}).items():
        if "arms" not in p:
            continue
        lines += ["", f"Paired {tag}, readings {p['post']}:", "",
                  "| arm | n | stable % | overturning % [95 %] | other % | L_min | aE | D_S | A | psi | logL |",
                  "|" + "---|" * 11]
        for arm, s in p["arms"].items():
            w = s["wilson"]["overturning"]
            ll = p["loglik_on" if arm == "on" else "loglik_off"]["total"]
            lines.append(f"| {arm} | {s['n']} | {100 * s['stable']:.1f} | {100 * s['overturning']:.1f} "
                         f"[{100 * w[0]:.1f}, {100 * w[1]:.1f}] | {100 * s['other']:.1f} | {s['L_min']:.0f} | "
                         f"{s['alpha_Emax']:.2f} | {s['D_Smax']:.1f} | {s['A_max']:.1f} | {s['psi']:.2f} | {ll:.1f} |")
        m = p["mcnemar"]
        lines.append(f"\nstable on - off {100 * m['diff']:+.1f} pt [{100 * m['diff_ci'][0]:+.1f}, "
                     f"{100 * m['diff_ci'][1]:+.1f}], b = {m['b']}, c = {m['c']}, exact McNemar p = {m['p']:.2g}")
    return "\n".join(lines) + "\n"

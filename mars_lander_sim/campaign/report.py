"""DIR/report.md with its PNGs: a finished campaign explained on its own, beside the paper.

Sections: set-up and arms, Table 6 with Wilson intervals (paper vs ours, per arm), every pair
of arms compared (exact McNemar, stable-rate difference with its interval, sample sizes, the
discordant samples with re-run commands, where on the field each arm saves or loses landings),
GNC faults per arm, medians with bootstrap intervals, the H_min statements of Section 6.2,
Figs. 14-17, failures by place, the worst samples with the commands that re-run each alone.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from mars_lander_sim.campaign import plots
from mars_lander_sim.campaign.analysis import (OUTPUTS, PAPER, PAPER_ARMS, Analysis, PairStats,
                                               analyse, arm, arm_names, display, regional_grid,
                                               worst_samples)
from mars_lander_sim.campaign.config import CampaignConfig
from mars_lander_sim.campaign.replay import TERRAIN_FILE, commands
from mars_lander_sim.campaign.engine import build_terrain, site_statistics, terrain_heights
from mars_lander_sim.campaign.stats import Rate
from mars_lander_sim.campaign.table import read_manifest

REPORT = "report.md"
#: Discordant samples per direction of a pair given with their re-run commands (all are listed).
RERUN_LISTED = 3


def _pct(p: float) -> str:
    return f"{100 * p:.1f} %"


def _gap(ours: Rate, paper: float) -> str:
    if ours.lo <= paper <= ours.hi:
        return "inside our 95 % CI"
    return (f"paper {'above' if paper > ours.hi else 'below'} our CI; ours - paper = "
            f"{100 * (ours.p - paper):+.1f} pt")


def _paper(a: str, key: str) -> float | None:
    return PAPER[PAPER_ARMS[a]].get(key) if a in PAPER_ARMS else None


def _table6(an: Analysis) -> list[str]:
    arms = list(an.arms)
    lines = ["| Arm | " + " | ".join(f"{label}: paper | {label}: ours [95 % Wilson CI]"
                                    for label in ("Overturning", "Other failure", "Stable")) + " |",
             "|---|" + "---|---|" * 3]
    for a in arms:
        cells = []
        for row in ("overturning", "other", "stable"):
            r: Rate = getattr(an.arms[a], row)
            pp = _paper(a, row)
            cells += ["n/a" if pp is None else _pct(pp),
                      f"{r.pct()} ({r.k}/{r.n})" + ("" if pp is None else f"; {_gap(r, pp)}")]
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    lines += ["", "The paper's thrusters-on column is our `paper` arm, its thrusters-off column our "
              "`none` arm.", "", "Failure kinds (first failing criterion, overturning first), ours:", "",
              "| Kind | " + " | ".join(arms) + " |", "|---|" + "---|" * len(arms)]
    kinds = sorted({k for a in arms for k in an.arms[a].kinds})
    for k in kinds:
        vals = [an.arms[a].kinds[k].pct(1) + f" ({an.arms[a].kinds[k].k})"
                if k in an.arms[a].kinds else "0" for a in arms]
        lines.append(f"| {k} | " + " | ".join(vals) + " |")
    return lines


def _pair_summary(an: Analysis) -> list[str]:
    if not an.pairs:
        return ["Only one arm was run: no paired comparison."]
    lines = ["| A vs B | pairs | stable A only | stable B only | exact McNemar p | stable A - B "
             "[95 % CI] | pairs for 80 % power | power at n |", "|---|---|---|---|---|---|---|---|"]
    for p in an.pairs:
        m = p.mcnemar
        need = "no effect seen" if p.n_needed is None else str(p.n_needed)
        power = "-" if p.power_at_n is None else f"{100 * p.power_at_n:.0f} %"
        lines.append(f"| {p.a} vs {p.b} | {m.n} | {m.b} | {m.c} | {m.p_value:.3g} | "
                     f"{100 * m.diff:+.2f} pt [{100 * m.diff_lo:+.2f}, {100 * m.diff_hi:+.2f}] | "
                     f"{need} | {power} |")
    lines += ["", "Exact McNemar: two-sided binomial test of b ~ Bin(b + c, 1/2) on the discordant "
              "pairs; the difference (b - c)/n with a continuity-corrected Wald interval; pairs "
              "needed from the observed discordant rates (Connor 1987), exact power at our n."]
    return lines


def _pair_detail(p: PairStats, tables: dict[str, pa.Table], out: Path, cfg: CampaignConfig,
                 arms_fp: dict[str, Any]) -> list[str]:
    m, mo = p.mcnemar, p.overturning
    lines = [f"### {p.a} versus {p.b}", "",
             f"Pairs: {m.n}. Stable with {p.a} but not {p.b}: **{m.b}**; stable with {p.b} but "
             f"not {p.a}: **{m.c}**; the rest agree. Exact McNemar **p = {m.p_value:.3g}**; stable "
             f"{p.a} - {p.b} = {100 * m.diff:+.2f} pt [{100 * m.diff_lo:+.2f}, {100 * m.diff_hi:+.2f}] "
             f"(95 %). Overturning alone: {mo.b} / {mo.c}, p = {mo.p_value:.3g}."]
    if p.n_needed is not None:
        lines.append(f"To tell {p.a} from {p.b} at alpha = 0.05 with 80 % power at these discordant "
                     f"rates ({100 * m.b / m.n:.2f} %, {100 * m.c / m.n:.2f} %): **{p.n_needed}** "
                     f"pairs (exact power at our {m.n}: {100 * (p.power_at_n or 0):.0f} %); "
                     f"unpaired: {p.n_needed_unpaired or 'n/a'} per arm.")
    if (p.a, p.b) == ("paper", "none"):
        lines.append(f"For the paper's 94.5 % vs 90.7 %: if every failure with thrusters on also "
                     f"failed without them (p10 = 3.8 %, p01 = 0, the most favourable case its "
                     f"Table 6 allows), {an_nested(p)} pairs would suffice; with unknown "
                     f"discordance the paper's 1500 pairs cannot be checked from its marginals.")
    lines.append("")
    for label, who, other, ks in ((f"{p.a} saves, {p.b} loses", p.a, p.b, p.only_a),
                                  (f"{p.b} saves, {p.a} loses", p.b, p.a, p.only_b)):
        lines.append(f"- {label} ({len(ks)}): samples {', '.join(map(str, ks)) or 'none'}")
        for k in ks[:RERUN_LISTED]:
            rows = {a: tables[a].filter(pc.equal(tables[a].column("sample"), k)).to_pylist()[0]
                    for a in (who, other)}
            lines.append(f"  - sample {k}: {who} {_verdict(rows[who])}, {other} "
                         f"{_verdict(rows[other])} (site {rows[who]['site_x_m']:.1f}, "
                         f"{rows[who]['site_y_m']:.1f} m); re-run:")
            lines.append("    ```bash")
            for a in (who, other):
                c = commands(out, cfg, rows[a], arms_fp)
                lines.append(f"    {c['campaign_rerun']}")
                if "land_campaign" in c:
                    lines.append(f"    {c['land_campaign']}")
                if "graph_campaign" in c:
                    lines.append(f"    {c['graph_campaign']}")
            lines.append("    ```")
    return lines + [""]


def an_nested(p: PairStats) -> int:
    """Pairs for the paper's marginals if nested (p10 = 3.8 %, p01 = 0)."""
    from mars_lander_sim.campaign.stats import mcnemar_sample_size

    return mcnemar_sample_size(0.945 - 0.907, 0.0)


def _verdict(row: dict[str, Any]) -> str:
    return "stable" if row["stable"] else str(row["failure"])


def _faults(tbl: pa.Table) -> list[str]:
    names = arm_names(tbl)
    lines = ["| Arm | samples with a GNC fault | missed commands | rejected commands | statuses |",
             "|---|---|---|---|---|"]
    any_fault = False
    for a in names:
        t = arm(tbl, a)
        st = t.column("gnc_status").to_pylist()
        bad = [s for s in st if s != "ok"]
        any_fault |= bool(bad)
        counts: dict[str, int] = {}
        for s in bad:
            for part in s.split(";"):
                counts[part] = counts.get(part, 0) + 1
        lines.append(f"| {a} | {len(bad)} of {t.num_rows} | {sum(t.column('gnc_missed').to_pylist())} | "
                     f"{sum(t.column('gnc_rejected').to_pylist())} | "
                     f"{', '.join(f'{k} {v}' for k, v in sorted(counts.items())) or 'ok'} |")
        faulty = [r for r in t.to_pylist() if r["gnc_status"] != "ok"][:10]
        for r in faulty:
            lines.append(f"| {a}, sample {r['sample']} | {r['gnc_status']} | {r['gnc_missed']} | "
                         f"{r['gnc_rejected']} | exit {r['gnc_exit']}; {_verdict(r)} |")
    if not any_fault:
        return ["No GNC faults: every control instant got a valid command (in-process arms "
                "cannot miss one)."]
    return lines + ["", "missed: control instants without a command within gnc_timeout_s; "
                    "rejected: NaN, inf or negative thrusts (the dynamics applies zero thrust "
                    "under policy 'zero'); exit: the GNC's exit code if it died before the landing "
                    "ended (-1: running to the end, as it should)."]


def _glance(an: Analysis) -> list[str]:
    """Every number the paper reports beside ours (arms paper and none), with the verdict of our
    95 % interval."""
    lines = ["| Paper's number | Paper | Ours [95 % CI] | Verdict |", "|---|---|---|---|"]

    def verdict(paper: float, lo: float, hi: float) -> str:
        return "reproduced (inside CI)" if lo <= paper <= hi else "gap"

    for a in [x for x in an.arms if x in PAPER_ARMS]:
        st, ref = an.arms[a], PAPER[PAPER_ARMS[a]]
        for row in ("stable", "overturning", "other"):
            r: Rate = getattr(st, row)
            lines.append(f"| {row}, arm {a} | {_pct(ref[row])} | {r.pct()} | "
                         f"{verdict(ref[row], r.lo, r.hi)} |")
        for name, _c, _f, unit, _t, _l in OUTPUTS:
            if name in ref:
                md = st.medians[name]
                lines.append(f"| median {name} ({unit}), arm {a} | {ref[name]:g} | "
                             f"{md.value:.2f} [{md.lo:.2f}, {md.hi:.2f}] | "
                             f"{verdict(ref[name], md.lo, md.hi)} |")
    if "paper" in an.arms:
        h = an.arms["paper"].h_min_below_200
        lines.append(f"| H_min < 200 mm, arm paper | 0.6 % | {h.pct()} | {verdict(0.006, h.lo, h.hi)} |")
        h3 = an.arms["paper"].h_min_300_500
        lines.append(f"| H_min in [300, 500] mm ('most'), arm paper | > 50 % | {h3.pct()} | "
                     f"{'reproduced' if h3.p > 0.5 else 'gap'} |")
    m = an.mcnemar
    if m is not None:
        lines.append(f"| stable paper - none | +3.8 pt | {100 * m.diff:+.2f} pt [{100 * m.diff_lo:+.2f},"
                     f" {100 * m.diff_hi:+.2f}] | {verdict(0.038, m.diff_lo, m.diff_hi)} |")
    if len(lines) == 2:
        return ["No arm here reproduces one of the paper's (paper = thrusters on, none = off)."]
    return lines


def _medians(an: Analysis) -> list[str]:
    arms = list(an.arms)
    lines = ["| Output | " + " | ".join(f"{a}: paper | {a}: ours [95 % bootstrap CI]"
                                          for a in arms) + " |",
             "|---|" + "---|---|" * len(arms)]
    for name, _col, _f, unit, _thr, _lower in OUTPUTS:
        cells = []
        for a in arms:
            md = an.arms[a].medians[name]
            paper = _paper(a, name)
            cells += ["n/a" if paper is None else f"{paper:g}",
                      f"{md.value:.2f} [{md.lo:.2f}, {md.hi:.2f}]"]
        lines.append(f"| {name} ({unit}) | " + " | ".join(cells) + " |")
    lines.append("")
    for a in arms:
        st = an.arms[a]
        lines.append(f"- arm {a}: H_min < 200 mm (nozzle may strike a rock; paper, thrusters on: "
                     f"0.6 %) {st.h_min_below_200.pct()} ({st.h_min_below_200.k}); H_min in "
                     f"[300, 500] mm (the paper: 'most') {st.h_min_300_500.pct()}.")
    return lines


def _worst(rows: list[dict[str, Any]], out: Path, cfg: CampaignConfig,
           arms_fp: dict[str, Any]) -> list[str]:
    lines = ["| Sample | Arm | Site (m) | v_x, v_h (m/s) | L_min (mm) | H_min (mm) | "
             "psi (deg) | Verdict |", "|---|---|---|---|---|---|---|---|"]
    blocks: list[str] = []
    labels = {"campaign_rerun": "# alone, by index, as the campaign ran it (any arm):",
              "land_campaign": "# alone, by index, with mars-lander land:",
              "graph_campaign": "# through the ROS 2 graph by index (terrain_node serves the "
                                "campaign field), to MCAP:",
              "land": "# alone, explicit:",
              "graph": "# through the ROS 2 graph, explicit (the dynamics reads the terrain file):"}
    for r in rows:
        k, name = r["sample"], r["arm"]
        verdict = _verdict(r)
        lines.append(
            f"| {k} | {name} | ({r['site_x_m']:.1f}, {r['site_y_m']:.1f}) | "
            f"{r['v_x']:.2f}, {r['v_h']:.2f} | {1e3 * r['l_min_m']:.0f} | "
            f"{1e3 * r['h_min_m']:.0f} | {r['psi_deg']:.1f} | {verdict} |")
        c = commands(out, cfg, r, arms_fp)
        blocks += [f"Sample {k}, arm {name} ({verdict}):", "", "```bash"]
        for key, label in labels.items():
            if key in c:
                blocks += [label, c[key]]
        blocks += ["```", ""]
    return lines + ["", *blocks]


def _place(on: pa.Table, place: dict[str, np.ndarray]) -> list[str]:
    slope, rough, misfit = place["slope_deg"], place["roughness_m"], place["misfit_m"]
    ok = np.asarray(on.column("stable").to_numpy(zero_copy_only=False), dtype=bool)
    kinds = np.asarray(on.column("failure").to_pylist())
    lines = ["| Group | Samples | Local slope median (deg) | Local slope p90 (deg) | "
             "Roughness median (mm) | Four-pad misfit median abs (mm) |", "|---|---|---|---|---|---|"]
    groups = [("stable", ok)] + [(k, kinds == k) for k in sorted(set(kinds[~ok]))]
    for name, m in groups:
        if m.any():
            lines.append(f"| {name} | {int(m.sum())} | {np.median(slope[m]):.1f} | "
                         f"{np.quantile(slope[m], 0.9):.1f} | {1e3 * np.median(rough[m]):.0f} | "
                         f"{1e3 * np.median(np.abs(misfit[m])):.0f} |")
    steep = slope > 15.0
    if steep.any():
        lines.append("")
        lines.append(f"Sites steeper than 15 deg: {int(steep.sum())} ({_pct(steep.mean())}), of "
                     f"which {_pct(np.mean(~ok[steep]))} fail; below 15 deg "
                     f"{_pct(np.mean(~ok[~steep]))} fail.")
    return lines


def _runs(out: Path) -> list[str]:
    p = out / "runs.jsonl"
    if not p.is_file():
        return []
    recs = [json.loads(line) for line in p.read_text().splitlines() if line.strip()]
    wall = sum(r["wall_s"] for r in recs)
    comp = sum(r["computed"] for r in recs)
    rate = comp / wall if wall > 0 else float("nan")
    return [f"Compute: {comp} landings over {len(recs)} invocation(s), {wall:.0f} s wall in all "
            f"({rate:.2f} landings/s); last run: workers {recs[-1]['workers']}, batch "
            f"{recs[-1]['batch_size']}, scheduler {recs[-1]['scheduler'] or 'local'}."]


def _arm_lines(names: list[str], arms_fp: dict[str, Any]) -> list[str]:
    lines = ["| Arm | Controller | Run | Fingerprint |", "|---|---|---|---|"]
    how = {"ros": "ROS 2 node through the lockstep graph", "none": "thrusters off"}
    for n in names:
        fp = arms_fp.get(n, {})
        kind = fp.get("kind", n)
        lines.append(f"| {n} | `{fp.get('controller', n)}` | {how.get(kind, 'in-process, batched')} "
                     f"| {fp.get('hash', 'n/a (older campaign)')} |")
    return lines


def write_report(out: str | os.PathLike[str], cfg: CampaignConfig, tbl: pa.Table) -> Path:
    """Write DIR/report.md and its figures from the consolidated table; returns the path."""
    outp = Path(out)
    man = read_manifest(outp)
    arms_fp = dict(man.get("arms") or {})
    an = analyse(tbl, cfg.seed, cfg.bootstrap)
    names = list(an.arms)
    tables = {a: arm(tbl, a) for a in names}
    first = tables["paper"] if "paper" in tables else tables[names[0]]
    first_name = "paper" if "paper" in tables else names[0]
    tfile = outp / TERRAIN_FILE
    if tfile.is_file():  # the campaign's own terrain, even if the generator changed since
        from mars_lander_terrain.io import load_terrain

        surface = load_terrain(tfile)
    else:
        surface = build_terrain(cfg)
    heights, extent = terrain_heights(surface, cfg)
    xy = np.column_stack([first.column("site_x_m").to_numpy(), first.column("site_y_m").to_numpy()])
    place = site_statistics(surface, xy, first.column("theta_x_deg").to_numpy())
    slope, rough = place["slope_deg"], place["roughness_m"]
    grid = regional_grid(first, cfg.terrain.length_m, cfg.terrain.width_m, cfg.grid_cell_m)
    from mars_lander_terrain.plots import plot_field

    figs = {"fig10": plot_field(surface, outp / "fig10_terrain.png", resolution=0.1),
            "fig14": plots.fig14_histograms(first, outp / "fig14_histograms.png", first_name),
            "fig15": plots.fig15_sites(first, heights, extent, grid, outp / "fig15_sites.png",
                                       first_name),
            "place": plots.fig_place(first, slope, rough, outp / "fig_place.png", first_name)}
    if len(names) > 1:
        figs["fig16"] = plots.fig16_boxes(tables, outp / "fig16_boxes.png")
        figs["fig17"] = plots.fig17_unstable(tables, heights, extent, outp / "fig17_unstable.png")
        figs["pairs"] = plots.fig_pairs(an.pairs, tables, heights, extent, outp / "fig_pairs.png")
    d = cfg.dispersions
    assert d is not None
    disp = ["| Condition | Law | Reason |", "|---|---|---|"]
    for name, law in d:
        spec = (f"normal(mean {law.mean:g}, sigma {law.sigma:g})" if law.dist == "normal"
                else f"uniform[{law.low:g}, {law.high:g}]")
        if law.clip_min is not None or law.clip_max is not None:
            spec += f", clipped to [{law.clip_min}, {law.clip_max}]"
        disp.append(f"| {name} | {spec} | {law.reason} |")
    t = cfg.terrain
    md = [
        "# Monte Carlo touchdown stability campaign (Section 6 of Dong et al. 2022)", "",
        f"Run directory `{outp}`, config hash `{man['config_hash']}`, seed {cfg.seed} "
        f"(sample k draws from `SeedSequence({cfg.seed}, spawn_key=(k,))`), {first.num_rows} "
        f"samples, each run by every arm ({', '.join(names)}: common random numbers). Results "
        f"table: `results.parquet` (one row per sample and arm).", "",
        *_runs(outp), "", "## Arms", "", *_arm_lines(names, arms_fp), "",
        "## Set-up (Fig. 13)", "",
        f"Terrain: {t.length_m:g} m x {t.width_m:g} m by Algorithm 1 (preset `{t.preset}`, sampler "
        f"`{t.sampler}`, seed {cfg.terrain_seed}, datum slope {t.alpha_s_deg:g} deg; "
        f"{surface.n_craters} craters, {surface.n_rocks} rocks, picture below). Sites "
        f"uniform over the field, {cfg.site_margin_m:g} m from each edge. Each landing runs "
        f"{cfg.t_end_s:g} s. Touchdown conditions (beta_v uniform, the rest normal, Section 6.2;"
        " our copy of the paper lacks Table 5, these laws are ours):", "", *disp, "",
        f"![Terrain (Fig. 10 analogue)]({figs['fig10'].name})", "",
        "## Reproduction at a glance (paper versus ours)", "", *_glance(an), "",
        "## Table 6: stability per arm", "", *_table6(an), "",
        "## Pairwise comparison of the arms (Section 6.3 generalised)", "", *_pair_summary(an), "",
    ]
    for p in an.pairs:
        md += _pair_detail(p, tables, outp, cfg, arms_fp)
    if "pairs" in figs:
        md += ["Where on the field each arm saves or loses landings against the other:", "",
               f"![Saves and losses per pair]({figs['pairs'].name})", ""]
    md += ["## GNC faults", "", *_faults(tbl), "",
           "## Medians (Fig. 16 text) and H_min (Section 6.2)", "", *_medians(an), "",
           f"## Fig. 14: distributions of the six outputs (arm {first_name})", "",
           f"![Fig. 14]({figs['fig14'].name})", "",
           f"## Fig. 15: landing sites and regional stability (arm {first_name})", "",
           f"![Fig. 15]({figs['fig15'].name})", ""]
    if "fig16" in figs:
        md += ["## Fig. 16: the outputs per arm", "", f"![Fig. 16]({figs['fig16'].name})",
               "", "## Fig. 17: unstable sites per arm", "",
               f"![Fig. 17]({figs['fig17'].name})", ""]
    md += [f"## Failures explained by place (arm {first_name})", "",
           "Local slope = the equivalent slope of the plane through the terrain under the four "
           "footpads at the site (legs at the sampled body yaw); misfit = how far the four pad "
           "points are from one plane; roughness = RMS of the terrain within 2 m about its own "
           "plane (mars_lander_terrain.sitestats).", "", *_place(first, place), "",
           f"![Failures by place]({figs['place'].name})", "",
           "## Worst samples, and how to re-run each alone", "",
           "Failures first, then the lowest L_min. Each sample re-runs alone from "
           "`terrain.npz` and the conditions stored in `results.parquet` (full precision).", "",
           *_worst(worst_samples(tbl, cfg.worst_samples), outp, cfg, arms_fp), ""]
    path = outp / REPORT
    tmp = outp / f".{REPORT}.{os.getpid()}.tmp"
    tmp.write_text("\n".join(md))
    os.replace(tmp, path)
    return path


def output_medians(tbl: pa.Table) -> dict[str, dict[str, float]]:
    """Plain medians per arm (by name) in display units (for scripts and calibration)."""
    res: dict[str, dict[str, float]] = {}
    for a in arm_names(tbl):
        t = arm(tbl, a)
        res[a] = {name: float(np.nanmedian(display(t, col))) for name, col, *_ in OUTPUTS}
    return res

"""DIR/report.md with its PNGs: a finished campaign explained on its own, beside the paper.

Sections: set-up, Table 6 with Wilson intervals (paper vs ours), the paired thrusters test,
medians with bootstrap intervals (paper vs ours), the H_min statements of Section 6.2,
Figs. 14-17, failures by place, the worst samples with the commands that re-run each alone.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from mars_lander_sim.campaign import plots
from mars_lander_sim.campaign.analysis import (OUTPUTS, PAPER, Analysis, analyse, arm,
                                               display, regional_grid, worst_samples)
from mars_lander_sim.campaign.config import CampaignConfig
from mars_lander_sim.campaign.replay import TERRAIN_FILE, commands
from mars_lander_sim.campaign.engine import build_terrain, site_statistics, terrain_heights
from mars_lander_sim.campaign.stats import Rate
from mars_lander_sim.campaign.table import read_manifest

REPORT = "report.md"


def _pct(p: float) -> str:
    return f"{100 * p:.1f} %"


def _gap(ours: Rate, paper: float) -> str:
    if ours.lo <= paper <= ours.hi:
        return "inside our 95 % CI"
    return (f"paper {'above' if paper > ours.hi else 'below'} our CI; ours - paper = "
            f"{100 * (ours.p - paper):+.1f} pt")


def _table6(an: Analysis) -> list[str]:
    arms = [a for a in ("on", "off") if a in an.arms]
    lines = ["| Thrusters | " + " | ".join(f"{a}: paper | {a}: ours [95 % Wilson CI] | {a}: gap"
                                          for a in arms) + " |",
             "|---|" + "---|---|---|" * len(arms)]
    for row in ("overturning", "other", "stable"):
        cells = []
        for a in arms:
            r: Rate = getattr(an.arms[a], row)
            cells += [_pct(PAPER[a][row]), f"{r.pct()} ({r.k}/{r.n})", _gap(r, PAPER[a][row])]
        label = {"overturning": "Overturning", "other": "Other failure", "stable": "Stable"}[row]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Failure kinds (first failing criterion, overturning first), ours:")
    lines.append("")
    lines.append("| Kind | " + " | ".join(arms) + " |")
    lines.append("|---|" + "---|" * len(arms))
    kinds = sorted({k for a in arms for k in an.arms[a].kinds})
    for k in kinds:
        vals = [an.arms[a].kinds[k].pct(1) + f" ({an.arms[a].kinds[k].k})"
                if k in an.arms[a].kinds else "0" for a in arms]
        lines.append(f"| {k} | " + " | ".join(vals) + " |")
    return lines


def _paired(an: Analysis) -> list[str]:
    m = an.mcnemar
    if m is None:
        return ["Only the thrusters-on arm was run (`--no-paired`): no paired comparison."]
    mo = an.mcnemar_overturning
    lines = [
        f"Pairs: {m.n}. Stable with thrusters on but not off (b): **{m.b}**; stable off but "
        f"not on (c): **{m.c}**; the rest agree.",
        "",
        f"- Exact McNemar test (two-sided binomial test of b ~ Bin(b + c, 1/2)): "
        f"**p = {m.p_value:.3g}**. Stable-rate difference on - off = {100 * m.diff:+.2f} pt "
        f"[{100 * m.diff_lo:+.2f}, {100 * m.diff_hi:+.2f}] (95 %).",
    ]
    if mo is not None:
        lines.append(f"- Same test on overturning alone: not overturned on / overturned off "
                     f"{mo.b}, the reverse {mo.c}, p = {mo.p_value:.3g}.")
    if an.n_needed is not None:
        lines.append(
            f"- Pairs needed to tell the arms apart at alpha = 0.05 with 80 % power, for our "
            f"discordant rates p10 = {100 * m.b / m.n:.2f} %, p01 = {100 * m.c / m.n:.2f} % "
            f"(Connor 1987): **{an.n_needed}**; exact power of the test at our {m.n} pairs: "
            f"{100 * (an.power_at_n or 0):.0f} %.")
    else:
        lines.append("- The arms have as many discordant pairs each way: no sample size tells "
                     "them apart (no effect seen).")
    if an.n_needed_unpaired is not None:
        lines.append(f"- An unpaired design (independent samples per arm) would need "
                     f"{an.n_needed_unpaired} per arm for our two stable rates.")
    lines.append(
        f"- For the paper's 94.5 % vs 90.7 %: if every failure with thrusters on also failed "
        f"without them (p10 = 3.8 %, p01 = 0, the most favourable case its Table 6 allows), "
        f"{an.n_needed_paper_nested} pairs would suffice; with unknown discordance the "
        f"paper's 1500 pairs cannot be checked from its marginals alone.")
    return lines


def _glance(an: Analysis) -> list[str]:
    """Every number the paper reports beside ours, with the verdict of our 95 % interval."""
    lines = ["| Paper's number | Paper | Ours [95 % CI] | Verdict |", "|---|---|---|---|"]

    def verdict(paper: float, lo: float, hi: float) -> str:
        return "reproduced (inside CI)" if lo <= paper <= hi else "gap"

    for a in [x for x in ("on", "off") if x in an.arms]:
        st = an.arms[a]
        for row in ("stable", "overturning", "other"):
            r: Rate = getattr(st, row)
            lines.append(f"| {row}, thrusters {a} | {_pct(PAPER[a][row])} | {r.pct()} | "
                         f"{verdict(PAPER[a][row], r.lo, r.hi)} |")
        for name, _c, _f, unit, _t, _l in OUTPUTS:
            if name in PAPER[a]:
                md = st.medians[name]
                lines.append(f"| median {name} ({unit}), thrusters {a} | {PAPER[a][name]:g} | "
                             f"{md.value:.2f} [{md.lo:.2f}, {md.hi:.2f}] | "
                             f"{verdict(PAPER[a][name], md.lo, md.hi)} |")
    on = an.arms["on"]
    h = on.h_min_below_200
    lines.append(f"| H_min < 200 mm, thrusters on | 0.6 % | {h.pct()} | "
                 f"{verdict(0.006, h.lo, h.hi)} |")
    h3 = on.h_min_300_500
    lines.append(f"| H_min in [300, 500] mm ('most') | > 50 % | {h3.pct()} | "
                 f"{'reproduced' if h3.p > 0.5 else 'gap'} |")
    m = an.mcnemar
    if m is not None:
        lines.append(f"| stable on - off | +3.8 pt | {100 * m.diff:+.2f} pt [{100 * m.diff_lo:+.2f},"
                     f" {100 * m.diff_hi:+.2f}] | {verdict(0.038, m.diff_lo, m.diff_hi)} |")
    return lines


def _medians(an: Analysis) -> list[str]:
    arms = [a for a in ("on", "off") if a in an.arms]
    lines = ["| Output | " + " | ".join(f"{a}: paper | {a}: ours [95 % bootstrap CI]"
                                          for a in arms) + " |",
             "|---|" + "---|---|" * len(arms)]
    for name, _col, _f, unit, _thr, _lower in OUTPUTS:
        cells = []
        for a in arms:
            md = an.arms[a].medians[name]
            paper = PAPER[a].get(name)
            cells += ["n/a" if paper is None else f"{paper:g}",
                      f"{md.value:.2f} [{md.lo:.2f}, {md.hi:.2f}]"]
        lines.append(f"| {name} ({unit}) | " + " | ".join(cells) + " |")
    on = an.arms["on"]
    lines += ["", f"- H_min < 200 mm (nozzle may strike a rock): paper 0.6 %, ours "
                  f"{on.h_min_below_200.pct()} ({on.h_min_below_200.k}).",
              f"- H_min in [300, 500] mm (the paper: 'most'): ours {on.h_min_300_500.pct()}."]
    return lines


def _worst(rows: list[dict[str, Any]], out: Path, cfg: CampaignConfig) -> list[str]:
    lines = ["| Sample | Thrusters | Site (m) | v_x, v_h (m/s) | L_min (mm) | H_min (mm) | "
             "psi (deg) | Verdict |", "|---|---|---|---|---|---|---|---|"]
    blocks: list[str] = []
    for r in rows:
        k, on = r["sample"], r["thrusters_on"]
        verdict = "stable" if r["stable"] else r["failure"]
        lines.append(
            f"| {k} | {'on' if on else 'off'} | ({r['site_x_m']:.1f}, {r['site_y_m']:.1f}) | "
            f"{r['v_x']:.2f}, {r['v_h']:.2f} | {1e3 * r['l_min_m']:.0f} | "
            f"{1e3 * r['h_min_m']:.0f} | {np.degrees(r['psi_rad']):.1f} | {verdict} |")
        c = commands(out, cfg, r)
        blocks += [f"Sample {k}, thrusters {'on' if on else 'off'} ({verdict}):", "", "```bash",
                   "# alone, by index:", c["land_campaign"],
                   "# through the ROS 2 graph by index (terrain_node serves the campaign field), to MCAP:",
                   c["graph_campaign"],
                   "# alone, explicit:", c["land"],
                   "# through the ROS 2 graph, explicit (the dynamics reads the terrain file):", c["graph"],
                   "```", ""]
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


def write_report(out: str | os.PathLike[str], cfg: CampaignConfig, tbl: pa.Table) -> Path:
    """Write DIR/report.md and its figures from the consolidated table; returns the path."""
    outp = Path(out)
    an = analyse(tbl, cfg.seed, cfg.bootstrap)
    on, off = arm(tbl, True), arm(tbl, False)
    tfile = outp / TERRAIN_FILE
    if tfile.is_file():  # the campaign's own terrain, even if the generator changed since
        from mars_lander_terrain.io import load_terrain

        surface = load_terrain(tfile)
    else:
        surface = build_terrain(cfg)
    heights, extent = terrain_heights(surface, cfg)
    xy = np.column_stack([on.column("site_x_m").to_numpy(), on.column("site_y_m").to_numpy()])
    place = site_statistics(surface, xy, on.column("theta_x_deg").to_numpy())
    slope, rough = place["slope_deg"], place["roughness_m"]
    grid = regional_grid(on, cfg.terrain.length_m, cfg.terrain.width_m, cfg.grid_cell_m)
    from mars_lander_terrain.plots import plot_field

    figs = {"fig10": plot_field(surface, outp / "fig10_terrain.png", resolution=0.1),
            "fig14": plots.fig14_histograms(on, outp / "fig14_histograms.png"),
            "fig15": plots.fig15_sites(on, heights, extent, grid, outp / "fig15_sites.png"),
            "place": plots.fig_place(on, slope, rough, outp / "fig_place.png")}
    if off.num_rows:
        figs["fig16"] = plots.fig16_boxes(on, off, outp / "fig16_boxes.png")
        figs["fig17"] = plots.fig17_unstable(on, off, heights, extent,
                                             outp / "fig17_unstable.png")
    man = read_manifest(outp)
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
        f"(sample k draws from `SeedSequence({cfg.seed}, spawn_key=(k,))`), {on.num_rows} "
        f"samples{', each also run with the thrusters off (paired twin)' if off.num_rows else ''}."
        f" Results table: `results.parquet` (one row per sample and arm).", "",
        *_runs(outp), "",
        "## Set-up (Fig. 13)", "",
        f"Terrain: {t.length_m:g} m x {t.width_m:g} m by Algorithm 1 (preset `{t.preset}`, sampler "
        f"`{t.sampler}`, seed {cfg.terrain_seed}, datum slope {t.alpha_s_deg:g} deg; "
        f"{surface.n_craters} craters, {surface.n_rocks} rocks, picture below). Sites "
        f"uniform over the field, {cfg.site_margin_m:g} m from each edge. Each landing runs "
        f"{cfg.t_end_s:g} s. Touchdown conditions (beta_v uniform, the rest normal, Section 6.2;"
        " our copy of the paper lacks Table 5, these laws are ours):", "", *disp, "",
        f"![Terrain (Fig. 10 analogue)]({figs['fig10'].name})", "",
        "## Reproduction at a glance (paper versus ours)", "", *_glance(an), "",
        "## Table 6: stability with thrusters on and off", "", *_table6(an), "",
        "## Paired comparison of the thrusters (Section 6.3)", "", *_paired(an), "",
        "## Medians (Fig. 16 text) and H_min (Section 6.2)", "", *_medians(an), "",
        "## Fig. 14: distributions of the six outputs", "", f"![Fig. 14]({figs['fig14'].name})",
        "", "## Fig. 15: landing sites and regional stability", "",
        f"![Fig. 15]({figs['fig15'].name})", "",
    ]
    if "fig16" in figs:
        md += ["## Fig. 16: thrusters on versus off", "", f"![Fig. 16]({figs['fig16'].name})",
               "", "## Fig. 17: unstable sites, thrusters on versus off", "",
               f"![Fig. 17]({figs['fig17'].name})", ""]
    md += ["## Failures explained by place", "",
           "Local slope = the equivalent slope of the plane through the terrain under the four "
           "footpads at the site (legs at the sampled body yaw); misfit = how far the four pad "
           "points are from one plane; roughness = RMS of the terrain within 2 m about its own "
           "plane (mars_lander_terrain.sitestats).", "", *_place(on, place), "",
           f"![Failures by place]({figs['place'].name})", "",
           "## Worst samples, and how to re-run each alone", "",
           "Failures first, then the lowest L_min. Each sample re-runs alone from "
           "`terrain.npz` and the conditions stored in `results.parquet` (full precision).", "",
           *_worst(worst_samples(tbl, cfg.worst_samples), outp, cfg), ""]
    path = outp / REPORT
    path.write_text("\n".join(md))
    return path


def output_medians(tbl: pa.Table) -> dict[str, dict[str, float]]:
    """Plain medians per arm in display units (for scripts and calibration)."""
    res: dict[str, dict[str, float]] = {}
    for a, on in (("on", True), ("off", False)):
        t = arm(tbl, on)
        if t.num_rows:
            res[a] = {name: float(np.nanmedian(display(t, col))) for name, col, *_ in OUTPUTS}
    return res

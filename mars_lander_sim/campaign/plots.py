"""Figures of the campaign report (matplotlib Agg): the analogues of the paper's Figs. 14-17,
a failures-by-place plot, and where each arm saves or loses landings against another. Each
function writes one PNG and returns its path. Maps on the shaded relief carry a colour bar of
the terrain height (m) and site markers with a dark edge, legible on every colour."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow as pa  # noqa: E402
from matplotlib.cm import ScalarMappable  # noqa: E402
from matplotlib.colors import LightSource, Normalize  # noqa: E402

from mars_lander_sim.campaign.analysis import OUTPUTS, display  # noqa: E402

DPI = 110
#: zlib level of the PNGs (PIL's default 6 spent a quarter of the report's CPU compressing;
#: level 1: the same pixels, files ~1.3x larger)
PNG_COMPRESS_LEVEL = 1
#: the last shaded relief (relief_image): its grid, the grid's key and the RGB image
_SHADED: dict[str, Any] = {}


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, bbox_inches="tight", pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    plt.close(fig)
    return path


def fig14_histograms(on: pa.Table, path: Path, arm_name: str = "paper") -> Path:
    """Fig. 14: histograms of the six outputs (thrusters on) with their Section 6.1 thresholds;
    each panel says which fraction of samples is on the failing side."""
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for ax, (name, col, _f, unit, thr, lower) in zip(axes.ravel(), OUTPUTS):
        v = display(on, col)
        v = v[np.isfinite(v)]
        hi = max(float(np.max(v)) if v.size else thr, thr) * 1.05
        lo = min(float(np.min(v)) if v.size else 0.0, 0.0)
        ax.hist(v, bins=40, range=(lo, hi), color="tab:blue", alpha=0.8)
        ax.axvline(thr, color="tab:red", ls="--", lw=1.5, label=f"threshold {thr:g} {unit}")
        bad = np.mean(v < thr) if lower else np.mean(v > thr)
        ax.set_title(f"{name}: {100 * bad:.1f} % {'<' if lower else '>'} {thr:g} {unit}")
        ax.set_xlabel(f"{name} ({unit})")
        ax.set_ylabel("samples")
        ax.legend(fontsize=8)
    fig.suptitle(f"Fig. 14 analogue: outputs of {on.num_rows} landings, arm {arm_name}")
    fig.subplots_adjust(hspace=0.45, wspace=0.3)
    return _save(fig, path)


def relief_image(heights: np.ndarray, extent: tuple[float, float, float, float],
                 ax: plt.Axes, colorbar: bool = True) -> None:
    """Shaded relief of a height grid (m) drawn into `ax`, with the light and colours of
    mars_lander_terrain.plots.plot_field (which draws the stand-alone Fig. 10 analogue), and a
    colour bar of the height (m) beside it."""
    cmap = plt.get_cmap("terrain")
    norm = Normalize(float(np.nanmin(heights)), float(np.nanmax(heights)))
    key = (id(heights), heights.shape, tuple(extent))
    if _SHADED.get("key") != key or _SHADED.get("heights") is not heights:
        # one shading per height grid: the report draws the same relief under four maps
        ls = LightSource(azdeg=315, altdeg=35)
        dx = (extent[1] - extent[0]) / max(heights.shape[1] - 1, 1)
        rgb = ls.shade(heights, cmap=cmap, norm=norm, vert_exag=1.0, dx=dx, dy=dx, blend_mode="soft")
        _SHADED.clear()
        _SHADED.update(key=key, heights=heights, rgb=rgb)
    ax.imshow(_SHADED["rgb"], origin="lower", extent=extent, interpolation="bilinear")
    if colorbar:
        ax.figure.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.85, pad=0.02,
                           label="terrain height (m)")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")


#: Failure kinds on the maps: colour and marker (filled, dark edge: legible on the relief).
KIND_STYLE = {"overturning": ("red", "X"), "attitude": ("orange", "D"),
              "nozzle_clearance": ("magenta", "v"), "strut_stroke": ("cyan", "s"),
              "buffer_rod": ("blue", "P"), "acceleration": ("yellow", "^")}
_EDGE: dict[str, Any] = {"edgecolors": "black", "linewidths": 0.7}


def _sites(ax: plt.Axes, t: pa.Table, stable_too: bool = True) -> None:
    """Sites of one arm: stable as small white dots, failures by kind (larger, dark-edged)."""
    x = t.column("site_x_m").to_numpy()
    y = t.column("site_y_m").to_numpy()
    ok = np.asarray(t.column("stable").to_numpy(zero_copy_only=False), dtype=bool)
    kinds = np.asarray(t.column("failure").to_pylist())
    if stable_too and ok.any():
        ax.scatter(x[ok], y[ok], s=9, c="white", edgecolors="black", linewidths=0.4, alpha=0.8,
                   label=f"stable ({ok.sum()})")
    for kind in sorted(set(kinds[~ok])):
        colour, marker = KIND_STYLE.get(kind, ("lightgrey", "o"))
        m = kinds == kind
        ax.scatter(x[m], y[m], s=60, c=colour, marker=marker, label=f"{kind} ({m.sum()})", **_EDGE)
    if len(ax.collections):
        ax.legend(loc="best", fontsize=8, framealpha=0.85)


def fig15_sites(on: pa.Table, heights: np.ndarray, extent: tuple[float, float, float, float],
                grid: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                path: Path, arm_name: str = "paper") -> Path:
    """Fig. 15: (a) landing sites on the shaded terrain (height colour bar), unstable ones
    marked by failure kind; (b) regional stability on the grid (stable fraction per cell,
    sample count inside)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(15, 6.4))
    relief_image(heights, extent, a)
    _sites(a, on)
    a.set_title(f"(a) landing sites, arm {arm_name}")
    xe, ye, frac, count = grid
    im = b.imshow(100 * frac, origin="lower", extent=(xe[0], xe[-1], ye[0], ye[-1]),
                  cmap="RdYlGn", vmin=0, vmax=100)
    for i in range(frac.shape[0]):
        for j in range(frac.shape[1]):
            if count[i, j] > 0:
                b.text((xe[j] + xe[j + 1]) / 2, (ye[i] + ye[i + 1]) / 2,
                       f"{100 * frac[i, j]:.0f}\n({int(count[i, j])})", ha="center",
                       va="center", fontsize=6)
    fig.colorbar(im, ax=b, label="stable (%)")
    cell = xe[1] - xe[0]
    b.set_title(f"(b) stable % per {cell:g} m x {cell:g} m cell (samples)")
    b.set_xlabel("x east (m)")
    b.set_ylabel("y north (m)")
    return _save(fig, path)


def fig16_boxes(tables: dict[str, pa.Table], path: Path) -> Path:
    """Fig. 16: box plots (median, quartiles, 1.5 IQR whiskers, outliers) per arm, same samples."""
    names = list(tables)
    fig, axes = plt.subplots(1, 6, figsize=(16 + 0.8 * max(len(names) - 2, 0), 4.5))
    for ax, (name, col, _f, unit, thr, _lower) in zip(axes, OUTPUTS):
        data = [d[np.isfinite(d)] for d in (display(tables[a], col) for a in names)]
        ax.boxplot(data, tick_labels=names, widths=0.6, flierprops={"markersize": 2})
        ax.axhline(thr, color="tab:red", ls="--", lw=1)
        ax.set_title(name)
        ax.set_ylabel(unit)
        ax.tick_params(axis="x", labelrotation=30)
    fig.suptitle("Fig. 16 analogue: outputs per arm (same samples); red: threshold")
    fig.tight_layout()
    return _save(fig, path)


def fig17_unstable(tables: dict[str, pa.Table], heights: np.ndarray,
                   extent: tuple[float, float, float, float], path: Path) -> Path:
    """Fig. 17: unstable sites of each arm, by failure kind, on the shaded terrain (height
    colour bar per panel)."""
    names = list(tables)
    fig, axes = plt.subplots(1, len(names), figsize=(6.8 * len(names), 6.0), squeeze=False)
    for ax, a in zip(axes[0], names):
        t = tables[a]
        relief_image(heights, extent, ax)
        _sites(ax, t, stable_too=False)
        ok = np.asarray(t.column("stable").to_numpy(zero_copy_only=False), dtype=bool)
        ax.set_title(f"unstable sites, arm {a}: {int((~ok).sum())} of {t.num_rows}")
    fig.suptitle("Fig. 17 analogue")
    return _save(fig, path)


def fig_pairs(pairs: list, tables: dict[str, pa.Table], heights: np.ndarray,
              extent: tuple[float, float, float, float], path: Path) -> Path:
    """Per pair of arms (A, B): the sites where A is stable and B not (A saves, green up
    triangles) and the reverse (A loses, red down triangles), on the shaded terrain."""
    n = max(len(pairs), 1)
    fig, axes = plt.subplots(1, n, figsize=(6.8 * n, 6.0), squeeze=False)
    for ax, p in zip(axes[0], pairs):
        relief_image(heights, extent, ax)
        t = tables[p.a]
        k = t.column("sample").to_numpy()
        x, y = t.column("site_x_m").to_numpy(), t.column("site_y_m").to_numpy()
        for ks, colour, marker, label in ((p.only_a, "lime", "^", f"{p.a} saves"),
                                          (p.only_b, "red", "v", f"{p.a} loses")):
            m = np.isin(k, ks)
            ax.scatter(x[m], y[m], s=80, c=colour, marker=marker, label=f"{label} ({m.sum()})",
                       **_EDGE)
        ax.legend(loc="best", fontsize=8, framealpha=0.85)
        ax.set_title(f"{p.a} vs {p.b}: McNemar p = {p.mcnemar.p_value:.3g}")
    fig.suptitle("Where each arm saves or loses landings (discordant samples)")
    return _save(fig, path)


def fig_place(on: pa.Table, slope_deg: np.ndarray, rough_m: np.ndarray, path: Path,
              arm_name: str = "paper") -> Path:
    """Failures by place: each site's local slope (deg) and roughness (m) under the footpads,
    stable vs unstable, and the unstable fraction by slope class."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 5))
    ok = np.asarray(on.column("stable").to_numpy(zero_copy_only=False), dtype=bool)
    a.scatter(slope_deg[ok], 1e3 * rough_m[ok], s=4, c="tab:green", alpha=0.5, label="stable")
    a.scatter(slope_deg[~ok], 1e3 * rough_m[~ok], s=24, c="red", marker="x", label="unstable")
    a.set_xlabel("local slope under the footpads (deg)")
    a.set_ylabel("local roughness (mm)")
    a.legend()
    edges = np.array([0, 2, 4, 6, 8, 10, 12, 15, 20, 25, 90], dtype=float)
    idx = np.clip(np.digitize(slope_deg, edges) - 1, 0, edges.size - 2)
    n = np.bincount(idx, minlength=edges.size - 1)
    bad = np.bincount(idx, weights=(~ok).astype(float), minlength=edges.size - 1)
    centres = np.arange(edges.size - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        b.bar(centres, 100 * np.where(n > 0, bad / np.maximum(n, 1), 0.0), color="tab:red")
    for c, k in zip(centres, n):
        b.text(c, 1, str(int(k)), ha="center", fontsize=7)
    b.set_xticks(centres, [f"{edges[i]:g}-{edges[i + 1]:g}" for i in centres], rotation=45)
    b.set_xlabel("local slope class (deg); numbers: samples in class")
    b.set_ylabel("unstable (%)")
    fig.suptitle(f"Failures by place (arm {arm_name})")
    fig.subplots_adjust(bottom=0.22, wspace=0.25)
    return _save(fig, path)

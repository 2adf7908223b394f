"""`mars-lander terrain generate|info`: make a random terrain, or describe a saved one.

generate: Algorithm 1 (or the exact sampler) from a preset and a seed, saved as .npz
(mars_lander_terrain.io) and optionally drawn as a shaded-relief PNG (Fig. 10 analogue).
info: counts by size class beside the laws' expectations, the largest crater and rock,
D_cmax of Algorithm 1 (15.8 m for the paper's defaults), and the datum slope.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from mars_lander_terrain.errors import TerrainConfigError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `terrain` subcommand with `generate` and `info`."""
    parser = subparsers.add_parser("terrain", help="generate or describe a random landing terrain",
                                   description="Random landing terrain of craters and rocks (paper Section 4).")
    sub = parser.add_subparsers(dest="terrain_command", metavar="ACTION")
    gen = sub.add_parser("generate", help="generate a terrain and save it (.npz)")
    gen.add_argument("--seed", type=int, default=0, help="random seed (non-negative integer)")
    gen.add_argument("--size", type=float, nargs=2, metavar=("L1", "L2"), default=None,
                     help="field size l1 l2 in m (default the preset's, 50 50)")
    gen.add_argument("--preset", default="paper-lunar", help="preset name or YAML path (default paper-lunar)")
    gen.add_argument("--sampler", choices=("algorithm1", "exact"), default=None,
                     help="size sampler (default the preset's: algorithm1)")
    gen.add_argument("--slope-deg", type=float, default=0.0, help="datum slope alpha_s, deg")
    gen.add_argument("--slope-azimuth-deg", type=float, default=0.0,
                     help="beta_s, azimuth of steepest descent from +x (east) towards +y, deg")
    gen.add_argument("--out", required=True, help="output terrain file (.npz); an existing file is refused")
    gen.add_argument("--png", default=None, help="also write a shaded-relief PNG here")
    gen.add_argument("--closeup-png", default=None, help="also write the crater/rock close-up (Fig. 9)")
    gen.add_argument("--force", action="store_true", help="overwrite existing --out / --png files")
    gen.add_argument("--max-features", type=int, default=None, metavar="N",
                     help="refuse fields expected to hold more craters + rocks than N "
                          "(default the preset's max_features, $MARS_LANDER_MAX_FEATURES or 1000000)")
    gen.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    gen.set_defaults(func=run)
    info = sub.add_parser("info", help="describe a saved terrain file")
    info.add_argument("file", help="terrain file (.npz) written by `terrain generate`")
    info.set_defaults(func=run)
    parser.set_defaults(func=run)


def _edges(d_min: float, d_max: float) -> list[float]:
    nice = [m * 10.0 ** e for e in range(-3, 4) for m in (1.0, 2.0, 5.0)]
    return [d_min] + [v for v in sorted(nice) if d_min * 1.0001 < v < d_max * 0.9999] + [d_max]


def _class_table(label: str, d: np.ndarray, law, area: float, d_min: float, d_top: float,
                 d_law_max: float) -> list[str]:
    edges = _edges(d_min, max(d_law_max, float(d.max()) if d.size else d_min))
    counts = np.histogram(d, edges)[0]
    rows = [f"{label} by size class (m): observed | expected S (N(a) - N(b)) up to {d_top:.3g} m"]
    for (a, b), c in zip(zip(edges[:-1], edges[1:]), counts):
        hi = min(b, d_top)
        expect = law.expected_count(area, a, hi) if hi > a else 0.0
        rows.append(f"  [{a:7.3g}, {b:7.3g})  {int(c):7d} | {expect:10.2f}")
    rows.append(f"  total               {d.size:7d} | {law.expected_count(area, d_min, d_top):10.2f}")
    return rows


def _info(path: str) -> int:
    from mars_lander_terrain.io import load_terrain
    from mars_lander_terrain.presets import parse_preset

    t = load_terrain(path)
    m = t.metadata
    x0, x1, y0, y1 = t.bounds
    area = (x1 - x0) * (y1 - y0)
    print(f"terrain: {path}")
    print(f"preset: {m.get('preset')}  seed: {m.get('seed')}  sampler: {m.get('sampler')}")
    print(f"field: [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m, area S = {area:g} m^2")
    print(f"datum slope alpha_s = {math.degrees(t.plane.alpha_s):.3f} deg, "
          f"beta_s (steepest descent, from +x) = {math.degrees(t.plane.beta_s):.3f} deg")
    print(f"craters: {t.n_craters}, rocks: {t.n_rocks}")
    dc, db = t.craters[:, 2], t.rocks[:, 2]
    if dc.size:
        k = int(np.argmax(dc))
        print(f"largest crater: D = {dc[k]:.3f} m at ({t.craters[k, 0]:.2f}, {t.craters[k, 1]:.2f}) m, "
              f"depth D/6 = {dc[k] / 6:.3f} m")
    if db.size:
        k = int(np.argmax(db))
        print(f"largest rock: D = {db[k]:.3f} m at ({t.rocks[k, 0]:.2f}, {t.rocks[k, 1]:.2f}) m, "
              f"height D/2 = {db[k] / 2:.3f} m")
    if "preset_data" in m:
        p = parse_preset(m["preset_data"], f"{path} metadata")
        c_law, r_law = p.craters.build(), p.rocks.build()
        d_cmax, d_bmax = c_law.d_for_one(area), r_law.d_for_one(area)
        print(f"Algorithm 1 D_cmax (N_c(D) S = 1) = {d_cmax:.2f} m, D_bmax (N_b(D) S = 1) = {d_bmax:.3f} m")
        alg1 = m.get("sampler") == "algorithm1"
        for line in _class_table("craters", dc, c_law, area, p.craters.d_min,
                                 d_cmax if alg1 else p.craters.d_max, p.craters.d_max):
            print(line)
        for line in _class_table("rocks", db, r_law, area, p.rocks.d_min,
                                 d_bmax if alg1 else p.rocks.d_max, p.rocks.d_max):
            print(line)
    return 0


def _outputs(args: argparse.Namespace) -> Path:
    """The .npz path to write; refuses existing outputs (unless --force) and non-PNG plot names."""
    out = Path(args.out)
    if out.suffix != ".npz":
        out = out.with_name(out.name + ".npz")
    for flag, value, suffix in (("--out", out, ".npz"), ("--png", args.png, ".png"),
                                ("--closeup-png", args.closeup_png, ".png")):
        if value is None:
            continue
        path = Path(value)
        if path.suffix.lower() != suffix:
            raise TerrainConfigError(f"{flag} {path}: the file name must end in {suffix}")
        if path.is_dir():
            raise TerrainConfigError(f"{flag} {path} is a directory")
        if path.exists() and not args.force:
            raise TerrainConfigError(f"{flag} {path} exists already; not overwriting (use --force)")
        parent = path.parent if str(path.parent) else Path(".")
        if parent.exists() and not os.access(parent, os.W_OK):
            raise TerrainConfigError(f"{flag} {path}: the directory {parent} is not writable")
    return out


class _Bar:
    """tqdm bars per stage (craters, rocks) on stderr; a no-op when disabled."""

    def __init__(self, disabled: bool) -> None:
        self.disabled = disabled
        self.bars: dict[str, Any] = {}

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.disabled:
            return
        from tqdm import tqdm

        bar = self.bars.get(stage)
        if bar is None:
            self.close()  # one bar at a time: the previous stage is done
            bar = self.bars[stage] = tqdm(total=total, desc=f"terrain {stage}", unit=" features",
                                          file=sys.stderr, leave=False, mininterval=0.5)
        bar.update(max(0, done - bar.n))

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        self.bars.clear()


@contextlib.contextmanager
def progress_bar(quiet: bool) -> Iterator[_Bar]:
    """Progress on stderr for terrain generation: off with --quiet or when stderr is no terminal."""
    bar = _Bar(quiet or not sys.stderr.isatty())
    try:
        yield bar
    finally:
        bar.close()


def run(args: argparse.Namespace) -> int:
    """Dispatch `terrain generate` / `terrain info`; returns the exit code."""
    action = getattr(args, "terrain_command", None)
    if action == "info":
        return _info(args.file)
    if action != "generate":
        raise TerrainConfigError("terrain: choose an action: generate, info (see mars-lander terrain --help)")
    from mars_lander_terrain.generate import generate_terrain
    from mars_lander_terrain.io import save_terrain

    out_path = _outputs(args)
    for name, value in (("--slope-deg", args.slope_deg), ("--slope-azimuth-deg", args.slope_azimuth_deg)):
        if not math.isfinite(value):
            raise TerrainConfigError(f"{name} must be finite (got {value})")
    if not 0.0 <= args.slope_deg < 90.0:
        raise TerrainConfigError(f"--slope-deg must be in [0, 90) deg (got {args.slope_deg})")
    with progress_bar(args.quiet) as bar:
        t = generate_terrain(args.preset, args.seed, tuple(args.size) if args.size else None, args.sampler,
                             math.radians(args.slope_deg), math.radians(args.slope_azimuth_deg),
                             max_features=args.max_features, progress=bar)
    out = save_terrain(t, out_path)
    print(f"wrote {out}: {t.n_craters} craters, {t.n_rocks} rocks "
          f"(preset {t.metadata['preset']}, seed {args.seed}, sampler {t.metadata['sampler']}, "
          f"D_cmax {t.metadata['d_cmax_alg1']:.2f} m)")
    if args.png or args.closeup_png:
        from mars_lander_terrain.plots import plot_closeups, plot_field

        if args.png:
            print(f"wrote {plot_field(t, args.png)}")
        if args.closeup_png:
            print(f"wrote {plot_closeups(args.closeup_png)}")
    return 0

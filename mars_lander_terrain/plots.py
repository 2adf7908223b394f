"""Pictures of a terrain with matplotlib (Agg backend, files only).

- `plot_field`: shaded relief of the whole field with a colour scale of height (m), the
  analogue of the paper's Fig. 10;
- `plot_closeups`: a single crater (Eq. 10-11) and a single rock (Eq. 12) as 3-D surfaces
  and radial profiles, the analogue of Fig. 9.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LightSource  # noqa: E402

from mars_lander_terrain.features import FeatureTerrain, crater_height, rock_height  # noqa: E402
from mars_lander_terrain.surface import PlaneSurface  # noqa: E402


def plot_field(terrain: FeatureTerrain, path: str | Path, resolution: float = 0.05,
               title: str | None = None, about_datum: bool | None = None) -> Path:
    """Shaded-relief PNG of the field (heights in m on a colour bar); returns the path.

    about_datum: colour the height above the datum plane instead of the absolute z (default:
    yes when the datum is sloped, so the craters and rocks stay visible).
    """
    x0, x1, y0, y1 = terrain.bounds
    nx = int(round((x1 - x0) / resolution)) + 1
    ny = int(round((y1 - y0) / resolution)) + 1
    xs, ys = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
    gx, gy = np.meshgrid(xs, ys)
    z = terrain.height(gx, gy)
    if about_datum is None:
        about_datum = terrain.plane.alpha_s > 0.0
    if about_datum:
        z = z - terrain.plane.height(gx, gy)
    ls = LightSource(azdeg=315, altdeg=35)
    cmap = plt.get_cmap("terrain")
    rgb = ls.shade(z, cmap=cmap, vert_exag=1.0, dx=resolution, dy=resolution, blend_mode="soft")
    fig, ax = plt.subplots(figsize=(8, 7), dpi=120)
    ax.imshow(rgb, origin="lower", extent=(x0, x1, y0, y1))
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(float(z.min()), float(z.max())))
    fig.colorbar(sm, ax=ax, label="height above the datum plane (m)" if about_datum else "height z (m)")
    m = terrain.metadata
    ax.set_title(title or f"{m.get('preset', '?')}, seed {m.get('seed', '?')}, {m.get('sampler', '?')}: "
                 f"{terrain.n_craters} craters, {terrain.n_rocks} rocks")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, bbox_inches="tight", pil_kwargs={"compress_level": 1})  # the same pixels, 3x faster than level 6
    plt.close(fig)
    return p


def plot_closeups(path: str | Path, crater_d: float = 2.0, rock_d: float = 0.5) -> Path:
    """Fig. 9 analogue: one crater (D = crater_d m) and one rock (D = rock_d m); returns path."""
    flat = PlaneSurface(0.0, 0.0)
    fig = plt.figure(figsize=(11, 8), dpi=110)
    for col, (kind, d) in enumerate((("crater", crater_d), ("rock", rock_d))):
        half = 1.2 * d if kind == "crater" else 0.8 * d
        feats = np.array([[0.0, 0.0, d]])
        t = FeatureTerrain(flat, feats if kind == "crater" else np.empty((0, 3)),
                           feats if kind == "rock" else np.empty((0, 3)), (-half, half, -half, half))
        g = np.linspace(-half, half, 161)
        gx, gy = np.meshgrid(g, g)
        z = t.height(gx, gy)
        ax = fig.add_subplot(2, 2, 1 + col, projection="3d")
        ax.plot_surface(gx, gy, z, cmap="terrain", linewidth=0, antialiased=True)
        ax.set_title(f"{kind}, D = {d:g} m ({'Eq. 10-11' if kind == 'crater' else 'Eq. 12'})")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.set_box_aspect((1, 1, 0.35))
        r = np.linspace(0.0, half, 400)
        zr = crater_height(r, d) if kind == "crater" else rock_height(r, d)
        ax2 = fig.add_subplot(2, 2, 3 + col)
        ax2.plot(r, zr)
        ax2.axhline(0.0, color="0.6", lw=0.8)
        ax2.set_xlabel("r (m)")
        ax2.set_ylabel("z (m)")
        ax2.set_aspect("equal")
        ax2.set_title("radial profile" + (": bowl depth D/6, rim to r = D" if kind == "crater" else ": cap height D/2"))
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(p)
    plt.close(fig)
    return p

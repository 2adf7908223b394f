"""Time-history plot of one landing (matplotlib, Agg): what an engineer looks at first."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mars_lander_sim.core.criteria import nozzle_clearance, overturning_distance
from mars_lander_sim.core.protocols import Surface
from mars_lander_sim.common.frames import R_from_quat
from mars_lander_sim.core.trajectory import Trajectory


def plot_landing(traj: Trajectory, surface: Surface, path: str | Path, title: str = "", k: int = 0,
                 thresholds: Any = None) -> Path:
    """Six panels: strut strokes, buffer-rod angles, body acceleration, L(t), H(t), attitude."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = traj.sample(k)
    t = tr.t
    fig, ax = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for i in range(4):
        for j in range(2):
            ax[0, 0].plot(t, tr.stroke[0, :, i, j] * 1e3, label=f"leg {i + 1} strut {j + 1}")
        ax[0, 1].plot(t, np.rad2deg(tr.alpha_e[0, :, i]), label=f"leg {i + 1}")
    ax[0, 0].set_ylabel("secondary-strut stroke D_S [mm]")
    ax[0, 0].legend(fontsize=7, ncol=2)
    ax[0, 1].set_ylabel("buffer-rod angle alpha_E [deg]")
    ax[0, 1].legend(fontsize=7)
    ax[1, 0].plot(t, np.linalg.norm(tr.accel[0], axis=-1))
    ax[1, 0].set_ylabel("main-body acceleration |a| [m/s^2]")
    ax[1, 1].plot(t, overturning_distance(tr)[0] * 1e3)
    ax[1, 1].set_ylabel("L(t), CoM to overturning plane [mm]")
    idx = np.arange(t.size)
    ax[2, 0].plot(t, nozzle_clearance(tr, surface, idx)[0] * 1e3)
    ax[2, 0].set_ylabel("H(t), nozzle clearance [mm]")
    R = R_from_quat(tr.quat[0])
    tilt = np.rad2deg(np.arccos(np.clip(R[:, 2, 2], -1, 1)))
    ax[2, 1].plot(t, tilt, label="tilt of the symmetry axis")
    ax[2, 1].set_ylabel("attitude [deg]")
    ax[2, 1].legend(fontsize=7)
    if thresholds is not None:
        ax[1, 1].axhline(thresholds.l_min * 1e3, color="r", ls="--", lw=0.8)
        ax[2, 0].axhline(thresholds.h_min * 1e3, color="r", ls="--", lw=0.8)
    tc = float(tr.t_contact[0])
    for a in ax.ravel():
        if np.isfinite(tc):
            a.axvline(tc, color="0.6", lw=0.6)
        a.grid(alpha=0.3)
    ax[2, 0].set_xlabel("time [s] (grey: first contact)")
    ax[2, 1].set_xlabel("time [s]")
    fig.suptitle(title or "touchdown time histories")
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p

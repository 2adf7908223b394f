"""Numbers of a finished campaign: per arm, rates with Wilson intervals and medians with
bootstrap intervals; per pair of arms, the exact McNemar test and the discordant samples; the
regional stability grid, and the paper's values.

Input is the consolidated results table (`table.SCHEMA`); display units are mm, deg, m/s^2.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pyarrow as pa

from mars_lander_sim.campaign.stats import (McNemar, Median, Rate, bootstrap_median,
                                            mcnemar_exact, mcnemar_power,
                                            mcnemar_sample_size, two_proportion_sample_size,
                                            wilson)
from mars_lander_sim.common.errors import CampaignError

#: Display name, table column, factor to the display unit, unit, threshold (display unit),
#: and whether the threshold is a lower bound (criterion passes above it). Section 6.1.
OUTPUTS: tuple[tuple[str, str, float, str, float, bool], ...] = (
    ("L_min", "l_min_m", 1e3, "mm", 50.0, True),
    ("H_min", "h_min_m", 1e3, "mm", 200.0, True),
    ("alpha_Emax", "alpha_e_max_deg", 1.0, "deg", 30.0, False),
    ("D_Smax", "d_s_max_m", 1e3, "mm", 100.0, False),
    ("A_max", "a_max_m_s2", 1.0, "m/s^2", 150.0, False),
    ("psi", "psi_deg", 1.0, "deg", 20.0, False),
)

#: The paper's Section 6 numbers (Table 6 and the text of 6.2-6.3), thrusters on / off.
PAPER: dict[str, dict[str, float]] = {
    "on": {"stable": 0.945, "overturning": 0.050, "other": 0.005, "L_min": 852.2,
           "alpha_Emax": 3.86, "D_Smax": 14.6, "A_max": 43.7, "psi": 1.50,
           "h_min_below_200": 0.006},
    "off": {"stable": 0.907, "overturning": 0.089, "other": 0.004, "L_min": 838.9,
            "alpha_Emax": 3.87, "D_Smax": 14.8, "A_max": 44.3, "psi": 1.63},
}


def display(tbl: pa.Table, column: str) -> np.ndarray:
    """A table column in its display unit (see OUTPUTS)."""
    factor = {c: f for _, c, f, _, _, _ in OUTPUTS}.get(column, 1.0)
    return np.asarray(tbl.column(column).to_numpy(zero_copy_only=False), dtype=float) * factor


#: Which of the paper's two arms an arm of ours reproduces (Table 6's thrusters on / off).
PAPER_ARMS: dict[str, str] = {"paper": "on", "none": "off"}


def arm_names(tbl: pa.Table) -> list[str]:
    """The arms of a table, in their order in it."""
    return list(dict.fromkeys(tbl.column("arm").to_pylist()))


def arm(tbl: pa.Table, which: str | bool) -> pa.Table:
    """The rows of one arm (by name), sorted by sample. `True` / `False` (before arms existed:
    thrusters on / off) select the one arm with thrusters on / off; CampaignError if several."""
    if isinstance(which, bool):
        on = np.asarray(tbl.column("thrusters_on").to_numpy(zero_copy_only=False)) == which
        names = sorted(set(np.asarray(tbl.column("arm").to_pylist(), dtype=object)[on]))
        if len(names) > 1:
            raise CampaignError(f"several arms with thrusters {'on' if which else 'off'} "
                                f"({', '.join(names)}): name one")
        mask = on
    else:
        mask = np.asarray(tbl.column("arm").to_pylist(), dtype=object) == which
    return tbl.filter(pa.array(mask)).sort_by("sample")


@dataclass
class PairStats:
    """Arm a against arm b on the same samples: exact McNemar (b = stable in a only, c = stable
    in b only), the same on overturning alone, sample sizes, and the discordant samples."""

    a: str
    b: str
    mcnemar: McNemar
    overturning: McNemar
    only_a: list[int]
    only_b: list[int]
    n_needed: int | None = None
    power_at_n: float | None = None
    n_needed_unpaired: int | None = None


@dataclass
class ArmStats:
    """Rates, failure kinds, medians and H_min fractions of one arm."""

    n: int
    stable: Rate
    overturning: Rate
    other: Rate
    kinds: dict[str, Rate]
    medians: dict[str, Median]
    h_min_below_200: Rate
    h_min_300_500: Rate


@dataclass
class Analysis:
    """Everything the report shows, computed once: per arm (by name, table order) and per pair."""

    arms: dict[str, ArmStats]
    pairs: list[PairStats] = field(default_factory=list)
    n_needed_paper_nested: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def pair(self, a: str, b: str) -> PairStats | None:
        """The comparison of arms a and b (in this order), if both ran."""
        return next((p for p in self.pairs if (p.a, p.b) == (a, b)), None)

    @property
    def mcnemar(self) -> McNemar | None:
        """The paper's thrusters test (arms paper versus none), if both ran."""
        p = self.pair("paper", "none")
        return None if p is None else p.mcnemar


def arm_stats(t: pa.Table, rng: np.random.Generator, n_boot: int) -> ArmStats:
    """Statistics of one arm's rows."""
    n = t.num_rows
    if n == 0:
        raise CampaignError("analysis: an arm has no samples")
    stable = np.asarray(t.column("stable").to_numpy(zero_copy_only=False), dtype=bool)
    failure = np.asarray(t.column("failure").to_pylist(), dtype=object)
    overturn = failure == "overturning"
    kinds = {str(k): wilson(int(np.sum(failure == k)), n) for k in sorted(set(failure))
             if k != "none"}
    medians = {name: bootstrap_median(display(t, col), rng, n_boot)
               for name, col, _, _, _, _ in OUTPUTS}
    h = display(t, "h_min_m")
    return ArmStats(n=n, stable=wilson(int(stable.sum()), n),
                    overturning=wilson(int(overturn.sum()), n),
                    other=wilson(int(np.sum(~stable & ~overturn)), n), kinds=kinds,
                    medians=medians, h_min_below_200=wilson(int(np.sum(h < 200.0)), n),
                    h_min_300_500=wilson(int(np.sum((h >= 300.0) & (h <= 500.0))), n))


def compare(ta: pa.Table, tb: pa.Table, a: str, b: str) -> PairStats:
    """Paired statistics of two arms' rows (same samples, sorted)."""
    if not np.array_equal(ta.column("sample").to_numpy(), tb.column("sample").to_numpy()):
        raise CampaignError(f"analysis: arms {a} and {b} do not hold the same samples")
    ok_a = np.asarray(ta.column("stable").to_numpy(zero_copy_only=False), dtype=bool)
    ok_b = np.asarray(tb.column("stable").to_numpy(zero_copy_only=False), dtype=bool)
    m = mcnemar_exact(ok_a, ok_b)
    ov_a = np.asarray(ta.column("failure").to_pylist()) == "overturning"
    ov_b = np.asarray(tb.column("failure").to_pylist()) == "overturning"
    k = ta.column("sample").to_numpy()
    res = PairStats(a, b, m, mcnemar_exact(~ov_a, ~ov_b), [int(x) for x in k[ok_a & ~ok_b]],
                    [int(x) for x in k[~ok_a & ok_b]])
    if m.b != m.c:
        res.n_needed = mcnemar_sample_size(m.b / m.n, m.c / m.n)
        res.power_at_n = mcnemar_power(m.n, m.b / m.n, m.c / m.n)
    p_a, p_b = float(ok_a.mean()), float(ok_b.mean())
    if p_a != p_b:
        res.n_needed_unpaired = two_proportion_sample_size(p_a, p_b)
    return res


def analyse(tbl: pa.Table, seed: int, n_boot: int = 2000) -> Analysis:
    """All statistics of a consolidated table: each arm, and every pair of arms (in table
    order); bootstrap seeded from the campaign seed, so the report is reproducible."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2**32 - 1,)))
    names = arm_names(tbl)
    tables = {n: arm(tbl, n) for n in names}
    res = Analysis(arms={n: arm_stats(tables[n], rng, n_boot) for n in names})
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            res.pairs.append(compare(tables[a], tables[b], a, b))
    # The paper's 94.5 % vs 90.7 % if every failure with thrusters on also fails without
    # them (the fewest discordant pairs its marginals allow): p10 = 3.8 %, p01 = 0.
    res.n_needed_paper_nested = mcnemar_sample_size(0.945 - 0.907, 0.0)
    return res


def regional_grid(t: pa.Table, length_m: float, width_m: float,
                  cell_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Stable fraction per cell (Fig. 15b): x edges, y edges (m), stable fraction (ny, nx),
    sample count (ny, nx); NaN where a cell holds no sample."""
    xe = np.arange(0.0, length_m + 1e-9, cell_m)
    ye = np.arange(0.0, width_m + 1e-9, cell_m)
    x = t.column("site_x_m").to_numpy()
    y = t.column("site_y_m").to_numpy()
    ok = np.asarray(t.column("stable").to_numpy(zero_copy_only=False), dtype=float)
    count, _, _ = np.histogram2d(y, x, bins=[ye, xe])
    good, _, _ = np.histogram2d(y, x, bins=[ye, xe], weights=ok)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(count > 0, good / np.maximum(count, 1), np.nan)
    return xe, ye, frac, count


def worst_samples(tbl: pa.Table, n: int) -> list[dict[str, Any]]:
    """The n worst rows (failures first, then the lowest L_min), either arm."""
    rows = tbl.to_pylist()
    rows.sort(key=lambda r: (bool(r["stable"]),
                             r["l_min_m"] if np.isfinite(r["l_min_m"]) else -np.inf))
    return rows[:n]

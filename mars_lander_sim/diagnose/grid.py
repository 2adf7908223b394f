"""The coarse (global) stage of the fit: grid points of a candidate's parameters.

Each candidate is first evaluated on a grid (docs/diagnose.md, step 4); the best distinct
points start the local stage (scipy.optimize.least_squares, localfit.py). Terms with shape
parameters (``Param.grid``) are searched by variable projection: the shape parameters on their
grids, the amplitude parameters solved linearly at each point.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.core.extensions.plugins import Term

FloatArray = NDArray[np.float64]


def grid_points(cls: type[Term], n1: int) -> list[FloatArray]:
    """Grid points of a candidate: n1 values (k = 1) or a 3^k design (k >= 2), null excluded
    (coarse: the best two distinct starts of each leading candidate go to the local stage)."""
    axes = []
    for p in cls.params:
        axes.append(axis_values(p, n1 if len(cls.params) == 1 else 3))
    pts = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(cls.params), -1).T
    null = np.array([p.null for p in cls.params])
    keep = [x for x in pts if not np.allclose(x, null)]
    return keep


def geometric(p: Any) -> bool:
    """True for a positive scale parameter over more than 5x (a frequency): its metric is the logarithm."""
    return bool(p.lo > 0 and p.hi / p.lo > 5)


#: "At the bound" (bounds.py, check 8) and "at the library limit" (rivalfit.py): within this
#: fraction of the parameter's range from it, in the grid metric of :func:`within_range_tol`.
BOUND_TOL = 0.01


def within_range_tol(p: Any, x: float, b: float, tol: float = BOUND_TOL) -> bool:
    """True when ``x`` lies within ``tol`` of parameter ``p``'s range from the value ``b``, in the
    parameter's grid metric (the logarithm for a geometric parameter, grid.geometric; linear
    otherwise): the distance bounds.near_bound measures, for any value of the range."""
    lo, hi = float(p.lo), float(p.hi)
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        return False
    if geometric(p):
        return bool(abs(np.log(max(x, lo)) - np.log(max(b, lo))) <= tol * (np.log(hi) - np.log(lo)))
    return bool(abs(x - b) <= tol * (hi - lo))


def axis_values(p: Any, m: int) -> FloatArray:
    """m grid values of parameter p over [lo, hi]: geometric for a positive scale parameter."""
    if geometric(p):
        return np.geomspace(p.lo, p.hi, m)
    return np.linspace(p.lo, p.hi, m)


#: Largest phase slip between neighbouring frequency grid points over the response's effective
#: duration, cycles: the nearest grid point is then at most 1/8 cycle off at the end, so the
#: linearly solved amplitude still correlates with the true response by sin(pi/4)/(pi/4) = 0.9.
PHASE_STEP_CYCLES = 0.25


def frequency_axis(p: Any, duration_s: float, zeta: float) -> FloatArray:
    """Frequency grid (Hz) over [p.lo, p.hi] fine enough for the phase of a damped mode.

    A mode of frequency f and damping ratio zeta rings for T_eff = min(T, 1 / (2 pi zeta f))
    (T = ``duration_s``, the record after touchdown); a frequency error df slips its phase by
    df T_eff cycles at the end. Steps df(f) = PHASE_STEP_CYCLES / T_eff(f): uniform
    (PHASE_STEP_CYCLES / T Hz) at low frequency, geometric (ratio 1 + 2 pi zeta PHASE_STEP_CYCLES)
    above 1 / (2 pi zeta T). Reason: the residual is oscillatory in f (docs/diagnose.md, step 4);
    the fixed 16-point geometric grid (22 % apart: 1 Hz at 4.5 Hz, a third of a cycle over the
    ~0.7 s the mode rings) left the local stage in the wrong part of the basin (seed 21 rec_002:
    4.28 Hz fitted, chi^2 13 326, against 11 412 at the truth's 4.83 Hz)."""
    lo, hi = float(p.lo), float(p.hi)
    T = max(float(duration_s), 1e-3)
    out = [lo]
    while out[-1] < hi:
        f = out[-1]
        t_eff = min(T, 1.0 / (2.0 * np.pi * max(zeta, 1e-6) * f))
        out.append(f + PHASE_STEP_CYCLES / t_eff)
    out[-1] = hi
    return np.array(out)


def shape_points(cls: type[Term], duration_s: float | None = None) -> tuple[list[FloatArray], list[int]] | None:
    """Coarse search by variable projection for a term with shape parameters (``Param.grid``).

    Returns the shape points (shape parameters on their grids, ``grid == 1`` ones and the
    ordinary ones at null) and the indices of the ordinary (amplitude) parameters, which are
    solved linearly at each point; None for a term without shape parameters. Given the record's
    duration after touchdown (``duration_s``), a frequency (unit Hz) gets the phase-resolved
    :func:`frequency_axis` (with the term's damping ratio ``zeta`` at its null, if it has one)
    instead of ``Param.grid`` values.
    """
    grids = [int(getattr(p, "grid", 0) or 0) for p in cls.params]
    if not any(g > 1 for g in grids):
        return None
    zeta = next((float(p.null) for p in cls.params if p.name == "zeta"), 0.05)

    def axis(p: Any, g: int) -> FloatArray:
        if g <= 1:
            return np.array([p.null])
        if duration_s is not None and p.unit == "Hz":
            return frequency_axis(p, duration_s, zeta)
        return axis_values(p, g)

    axes = [axis(p, g) for p, g in zip(cls.params, grids)]
    pts = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(cls.params), -1).T
    return [x.astype(float) for x in pts], [j for j, g in enumerate(grids) if g == 0]


def profile_minima(chis: list[float] | FloatArray) -> list[int]:
    """Indices of the local minima of a 1-D profile chi^2(shape) (each no higher than its
    neighbours), lowest first: the distinct basins of an oscillatory residual."""
    c = np.asarray(chis, dtype=float)
    if c.size == 0:
        return []
    left = np.concatenate([[np.inf], c[:-1]])
    right = np.concatenate([c[1:], [np.inf]])
    idx = np.flatnonzero((c <= left) & (c <= right))
    return [int(i) for i in idx[np.argsort(c[idx], kind="stable")]]


def other_basin(profile: list[tuple[float, FloatArray]], shape_idx: int, x_first: FloatArray) -> FloatArray | None:
    """The best start in another basin of a variable-projection profile (grid order: (chi^2, point)
    per shape value of parameter ``shape_idx``): the lowest local minimum more than one grid step
    from the first start ``x_first``'s shape value; None if there is none. The multi-start of the
    local stage for a term with one shape parameter: the best other grid point (fitting.py) is
    usually the neighbour of the first, in the same basin, or far off in chi^2."""
    if len(profile) < 3:
        return None
    s = np.array([x[shape_idx] for _c, x in profile])
    i0 = int(np.argmin(np.abs(s - x_first[shape_idx])))
    for i in profile_minima([c for c, _x in profile]):
        if abs(i - i0) > 1:
            return profile[i][1]
    return None


#: The screening model's fine scheme (multi-fidelity, docs/diagnose.md "Session 10: diagnosis
#: speed"; off by default, ``Diagnoser.screen_dt`` 0): with ``screen_dt`` (e.g. 1e-4 s: half the
#: impact steps of the 5e-5 s euler model) the linear starts and the grid run on
#: ``sim.fine_scheme: sdirk2`` and are shifted onto the full model by its nominal (below); the
#: local stage, the polish, the acceptance and the model uncertainty stay on the full model.
#: Not adopted: the shift is not enough for a weak mismatch (generate(9, 1) rec_008: four physical
#: candidates' best grid chi^2 6198-6706 on it against 2722-3487 refined on the full model, the
#: nominal 3587, so they were not refined and the best candidate changed).
SCREEN_SCHEME = "sdirk2"


def screen_config(cfg: Any, dt: float) -> Any:
    """The screening model of a diagnosis config: ``sim.dt_impact`` = dt (s), the fine scheme
    SCREEN_SCHEME; everything else (output step, horizon, the step after the impact) the same."""
    return cfg.with_updates(**{"sim.dt_impact": float(dt), "sim.fine_scheme": SCREEN_SCHEME})


def screen_z(d: Any, rows: list[tuple[str, FloatArray]]) -> list[FloatArray]:
    """Normalised residual vectors of rows (candidate name, theta) on the screening model of a
    Diagnoser ``d`` (``d.screen_dt`` s), shifted onto the full model additively:
    z(row) = z_s(row) + (z(nominal) - z_s(nominal)), z_s on the screening model (the
    screening nominal: the first screened row's term at its null, in the first screened batch). So a row without effect gives the full model's nominal vector exactly, and a
    difference of two rows (the linear starts' finite differences) is the screening model's.
    Rows of sensor-only terms (no simulation) and of exact config forms go through
    ``d._batch_z`` (the full model) unchanged. Screened vectors are kept in ``d._zscreen`` by
    row, apart from the full model's cache. The shift's error is second order: the term's effect
    times the models' difference (measured in docs/diagnose.md)."""
    from mars_lander_sim.core.extensions.plugins import is_sensor_only

    exact: set[str] = getattr(d, "config_form_", set())
    full = [i for i, (nm, _) in enumerate(rows) if nm in exact or is_sensor_only(d.library_[nm])]
    out: list[FloatArray | None] = [None] * len(rows)
    for i, z in zip(full, d._batch_z([rows[i] for i in full]) if full else []):
        out[i] = z
    cache: dict[Any, FloatArray] = d._zscreen
    keys = {i: (rows[i][0], np.asarray(rows[i][1], dtype=float).tobytes()) for i in range(len(rows)) if i not in full}
    todo: dict[Any, int] = {}
    for i, key in keys.items():
        if key not in cache and key not in todo:
            todo[key] = i
    if todo:
        cfg_full = d.cfg_run_
        if getattr(d, "_screen_cfg", None) is None:
            d._screen_cfg = screen_config(cfg_full, d.screen_dt)
        d.cfg_run_ = d._screen_cfg
        batch = [rows[i] for i in todo.values()]
        key0 = None
        if getattr(d, "_screen_shift", None) is None:  # the screening nominal: a null row, stepped per
            nm = batch[0][0]  # output interval as every row with a term is (the sdirk2 kick's
            null = np.array([p.null for p in d.library_[nm].params], dtype=float)  # extrapolation
            key0 = (nm, null.tobytes())  # restarts at each kernel call, and a run without terms is
            if key0 not in todo:  # stepped per control period: 1.4 noise units off on rec_001 of
                batch = [(nm, null)] + batch  # generate(9, 1))
        try:
            zs = d._batch_z_sim(batch)
        finally:
            d.cfg_run_ = cfg_full
        if key0 is not None:
            if len(zs) > len(todo):
                z_null, zs = zs[0], zs[1:]
            else:
                z_null = zs[list(todo).index(key0)]
            d._screen_shift = z_null
        for key, z in zip(todo, zs):
            cache[key] = d._z_nominal + (z - d._screen_shift)  # (a row without effect: the nominal exactly)
    for i, key in keys.items():
        out[i] = cache[key].copy()
    return out  # type: ignore[return-value]


def simulate_linear_starts(best_pt: dict[str, tuple[float, FloatArray]], projected: list[tuple[tuple[str, FloatArray], float]],
                           refined: set[str], batch_z: Any) -> None:
    """Give a refined candidate whose best start is a projected point (variable projection: its
    chi^2 is the linear model's) the simulated chi^2 of that point, in place in ``best_pt``, before
    the local stage's result is compared with it. ``projected``: the projected ((name, x), linear
    chi^2) entries; ``batch_z``: rows -> residual vectors (Diagnoser._batch_z, one batch).

    Found on fresh seed 44 rec_002 (session 16, a pendulum slosh 112.9 kg at 1.90 Hz): the slosh's
    projected start had a linear chi^2 of 20 359 and a simulated one of 35 031; the local stage
    reached 23 710, "worse" than the linear figure, so the ranking kept the start, and the verdict,
    reading its prediction, found the accelerometer made worse than the nominal."""
    lin = {(nm, np.asarray(x, dtype=float).tobytes()) for (nm, x), _c in projected}
    redo = sorted(nm for nm in refined if (nm, np.asarray(best_pt[nm][1], dtype=float).tobytes()) in lin)
    if not redo:
        return
    for nm, z in zip(redo, batch_z([(nm, best_pt[nm][1]) for nm in redo])):
        best_pt[nm] = (float(z @ z), best_pt[nm][1])


def linear_starts(d: Any) -> dict[str, FloatArray]:
    """Gauss-Newton step from 'absent' for every candidate of a Diagnoser ``d`` (one batch of finite differences):
    theta* = null - (J^T J)^-1 J^T z0, clipped to the bounds; also flags insensitive terms."""
    rows: list[tuple[str, FloatArray]] = []
    for name, cls in d.library_.items():
        null = np.array([p.null for p in cls.params])
        for j, p in enumerate(cls.params):
            x = null.copy()
            x[j] += 0.1 * p.scale
            rows.append((name, x))
    zs = d._screen_z(rows)
    z0 = d._z_nominal
    out: dict[str, FloatArray] = {}
    d.insensitive_ = []
    i = 0
    for name, cls in d.library_.items():
        k = len(cls.params)
        null = np.array([p.null for p in cls.params])
        J = np.column_stack([(zs[i + j] - z0) / (0.1 * cls.params[j].scale) for j in range(k)])
        i += k
        if not np.any(np.abs(J) > 1e-9):
            d.insensitive_.append(name)
            continue
        A = J.T @ J
        step = -np.linalg.lstsq(A + 1e-9 * np.eye(k) * np.trace(A), J.T @ z0, rcond=None)[0]
        lo = np.array([p.lo for p in cls.params])
        hi = np.array([p.hi for p in cls.params])
        out[name] = np.clip(null + step, lo, hi)
    return out

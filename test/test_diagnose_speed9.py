"""Session 9's diagnosis-speed levers (issue 13): the polish's gain rule (measured, off by default), the bench's settings."""
from __future__ import annotations

import numpy as np
import pytest

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose import polish

N = 5000  # residuals: sqrt(2 n) = 100, the gain rule's unit


class _Two:
    """A two-parameter stand-in term (bounds and scales only: polish reads nothing else)."""

    params = (Param("a", "1", -10.0, 10.0, 1.0), Param("b", "1", -10.0, 10.0, 1.0))


def _evaluate(target: np.ndarray, curvature: float, calls: list[int]):
    """z(theta) = curvature * (theta - target) spread over N residuals, plus a fixed noise part;
    records the rows of every batch."""
    rng = np.random.default_rng(3)
    noise = rng.standard_normal(N)
    basis = rng.standard_normal((N, 2)) / np.sqrt(N)

    def ev(rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
        calls.append(len(rows))
        out = []
        for _name, th in rows:
            d = np.asarray(th, dtype=float) - target
            out.append(noise + curvature * basis @ d + 0.2 * curvature * basis @ (d * np.abs(d)))
        return out
    return ev


def _both(start: np.ndarray, target: np.ndarray, curvature: float) -> dict[float | None, tuple[tuple, list[int]]]:
    """polish.polish from ``start`` without and with the gain rule: (result, batch sizes)."""
    res = {}
    old = polish.POLISH_STOP_GAIN
    for stop in (None, 1.0):
        polish.POLISH_STOP_GAIN = stop
        try:
            calls: list[int] = []
            res[stop] = (polish.polish("two", _Two, start.copy(), _evaluate(target, curvature, calls)), calls)
        finally:
            polish.POLISH_STOP_GAIN = old
    return res


def test_polish_converged_start_stops_after_three_stencils() -> None:
    """A start at the optimum gains less than sqrt(2 n): with the rule three stencils (no fourth,
    no final evaluation), a chi^2 within sqrt(2 n) of the full run's and the stencil's Jacobian."""
    target = np.array([1.0, -2.0])
    res = _both(target, target, 30.0)
    (x0, z0, J0, c0), calls0 = res[None]
    (x1, z1, J1, c1), calls1 = res[1.0]
    assert calls0 == [5, 5, 5, 5, 1] and calls1 == [5, 5, 5]
    assert c1 - c0 < np.sqrt(2.0 * N) and c1 == pytest.approx(float(z1 @ z1))
    assert J1.shape == (N, 2) and np.all(np.abs(J1) > 0)
    assert np.linalg.norm(x1 - target) < 0.1


def test_polish_far_start_keeps_iterating_while_it_gains() -> None:
    """A start far from the optimum gains far more than sqrt(2 n) per iteration: the rule does
    not stop it, the result is the one without the rule, to the bit."""
    target = np.array([2.0, -1.5])
    res = _both(np.array([-1.0, 1.0]), target, 3000.0)
    (x0, z0, J0, c0), calls0 = res[None]
    (x1, z1, J1, c1), calls1 = res[1.0]
    assert calls1 == calls0 == [5, 5, 5, 5, 1]
    assert np.array_equal(x0, x1) and np.array_equal(J0, J1) and c0 == c1
    assert np.linalg.norm(x1 - target) < 0.05


def test_bench_settings_parse_numbers() -> None:
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("bench_diagnose", Path(__file__).resolve().parents[1] / "scripts" / "bench_diagnose.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.parse_kw(["dt=1e-4", "grid=5", "top_k=-2"]) == {"dt": 1e-4, "grid": 5, "top_k": -2}
    assert isinstance(mod.parse_kw(["grid=5"])["grid"], int)
    with pytest.raises(SystemExit, match="NAME=VALUE"):
        mod.parse_kw(["dt"])

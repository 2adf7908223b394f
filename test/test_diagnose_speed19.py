"""The sensor glitch scan's quadratic form on BLAS (sensorscan._quad; session 19, dspeed19): equal to the
three-operand np.einsum it replaces to round-off, and the scan's Z, amplitudes and starts with it equal to
those with the einsum within 1e-9 (synthetic signals with a model-uncertainty basis; no simulation).

    python -m pytest test/test_diagnose_speed19.py -q --noconftest
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mars_lander_sim.diagnose import sensorscan as ss
from mars_lander_sim.diagnose.detect import SignalSeries


def _old(a: Any, Mi: Any) -> Any:
    return np.einsum("ij,jk,ik->i", a, Mi, a)


def test_the_form_is_the_einsum_to_round_off() -> None:
    rng = np.random.default_rng(1)
    for n, c in ((1, 1), (7, 3), (900, 60)):
        a = rng.normal(size=(n, c)) * 10.0 ** rng.uniform(-3, 3, size=(n, 1))
        B = rng.normal(size=(c, c))
        Mi: Any = np.linalg.inv(np.eye(c) + B @ B.T)
        new, old = ss._quad(a, Mi), _old(a, Mi)
        assert new.shape == (n,)
        np.testing.assert_allclose(new, old, rtol=1e-12, atol=1e-12 * float(np.max(np.abs(old))))


def test_the_scan_is_the_einsum_scan(monkeypatch: pytest.MonkeyPatch) -> None:
    """A box glitch on one of three signals sharing an 8-column uncertainty basis: every shape's Z,
    amplitude, start and length with the BLAS form and with the einsum (within 1e-9 relative), and the
    strongest box where the glitch is."""
    rng = np.random.default_rng(2)
    T, dt, sigma = 800, 1e-3, 0.3
    t: Any = np.arange(T) * dt
    U = rng.normal(size=(T, 8)) * 0.05
    ser = []
    for j in range(3):
        r = rng.normal(0.0, sigma, T) + U @ rng.normal(size=8)
        if j == 1:
            r[300:320] += 1.5  # a 20 ms box at 0.3 s
        ser.append(SignalSeries("accel", f"f_{'xyz'[j]}", t, r, np.full(T, sigma ** 2), U.copy()))
    Minv, w = ss.woodbury(ser)
    y = np.cumsum(rng.normal(size=T)) * 0.01
    new = ss.scan_signal(ser[1], y, Minv, w, 0.05, 0.7)
    monkeypatch.setattr(ss, "_quad", _old)
    old = ss.scan_signal(ser[1], y, Minv, w, 0.05, 0.7)
    assert set(new) == set(old) == set(ss.SHAPES)
    for shape in ss.SHAPES:
        for a, b in zip(new[shape], old[shape]):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * float(np.max(np.abs(b))))
    z, _, t0, L = new["box"]
    k = int(np.argmax(np.abs(z)))
    assert abs(t0[k] - 0.3) < 0.005 and abs(z[k]) > 10.0

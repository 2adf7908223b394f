"""Fast tests of the decision (decide.py, acceptance.py) on toy residual vectors (issue 16, session 6):
a signal made worse in sample is judged with the touchdown conditions re-estimated within their
uncertainty, and the rivals' channel hold-out is re-simulated, not linearised."""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.acceptance import channel_cv, conditions_adjusted, worse_signals


class _Quad:
    """A one-parameter toy candidate."""

    name = "quad"
    params = (Param("a", "1", -10.0, 10.0, 1.0),)


def _fake(z0: np.ndarray, labels: list[tuple[str, str]], U: np.ndarray, simulate: Any = None) -> Any:
    """The attributes the decision reads, over a toy 'simulator' simulate(theta) -> z."""
    return SimpleNamespace(_zsignals=lambda: labels, _z_nominal=z0, _zbasis=lambda: U, library_={"quad": _Quad},
                           _batch_z=lambda rows: [simulate(np.asarray(th, dtype=float)) for _n, th in rows])


def test_conditions_adjusted_residual_is_the_woodbury_split() -> None:
    """z^T (I + U U^T)^-1 z = r^T r + eta^T eta with r = z - U eta; a residual the basis spans
    (a 1-sigma condition error, 10 times over) is removed but for the prior's shrinkage."""
    rng = np.random.default_rng(1)
    n, m = 600, 4
    U = rng.normal(size=(n, m)) * 0.2
    z = rng.normal(size=n) + U @ np.array([10.0, -5.0, 0.0, 3.0])
    r = conditions_adjusted(z, U)
    eta = np.linalg.solve(np.eye(m) + U.T @ U, U.T @ z)
    assert np.allclose(r, z - U @ eta)
    assert np.isclose(z @ np.linalg.solve(np.eye(n) + U @ U.T, z), r @ r + eta @ eta)
    assert r @ r < 0.5 * (z @ z) and abs(r @ r - n) < 5 * np.sqrt(2 * n)
    assert np.array_equal(conditions_adjusted(z, np.zeros((n, 0))), z)


def test_a_signal_made_worse_is_rejected_unless_the_conditions_account_for_it() -> None:
    """Check 1 (acceptance.worse_signals), the session-5 regression: a term that makes a signal
    worse than the nominal in sample by less than 3 noise floors of RMS was passed. Now the rise is
    judged again with the conditions re-estimated within their uncertainty (the basis U): a rise the
    conditions' error explains (a true CoM offset makes the pose worse until the attitude is
    re-estimated: benchmark seed 4 rec_003) passes; one they cannot explain (the tether snag's
    strokes, named com_offset) is rejected, though its RMS rises by only 2 floors."""
    rng = np.random.default_rng(7)
    n = 800
    labels = [("pose", "h_m")] * n + [("strokes", "stroke_1_1")] * n
    t = np.linspace(0.0, 1.0, n)
    u = np.concatenate([np.sin(3.0 * t), np.zeros(n)])       # a condition's 1-sigma response: the pose only
    U = u[:, None]
    noise = rng.normal(size=2 * n)
    z0 = noise.copy()
    # (1) the term's residual on the pose = noise + 2 units of the condition's response: an
    # RMS rise of ~1.4 floors, a chi^2 rise of ~1600 (> 5 sqrt(2 n) = 200), spanned by U
    z_cond = noise + 2.0 * u
    assert (z_cond[:n] @ z_cond[:n]) - (z0[:n] @ z0[:n]) > 5 * np.sqrt(2 * n)
    assert worse_signals(_fake(z0, labels, U), z_cond) == []
    # (2) the same rise in a shape no condition makes (a step): rejected, by the adjusted rule
    z_form = noise + 2.0 * np.concatenate([(t > 0.5) * 1.4, np.zeros(n)])
    w = worse_signals(_fake(z0, labels, U), z_form)
    assert [x["signal"] for x in w] == ["h_m"] and w[0]["rule"] == "conditions re-estimated"
    assert np.sqrt(w[0]["chi2_term"] / n) - np.sqrt(w[0]["chi2_nominal"] / n) < 3.0  # below the old RMS rule
    # (3) a signal the term improves is never "worse", whatever the adjustment does
    z_better = noise * 0.9
    assert worse_signals(_fake(z0, labels, U), z_better) == []


def test_channel_hold_out_is_resimulated_where_the_linearisation_fails() -> None:
    """acceptance.channel_cv: the step fitted without a channel is re-simulated (and clipped to the
    bounds). A toy with a saturating channel s (z = tanh(0.5) - tanh(a)) and a biased linear one l
    (its own optimum a = 3): at the joint fit a = 2.9 the saturating channel alone asks for a huge
    step, whose linearised prediction of l has nothing to do with the model's own."""
    rng = np.random.default_rng(3)
    n = 400
    labels = [("l", "x")] * n + [("s", "x")] * n
    nl, ns = rng.normal(size=n) * 0.1, rng.normal(size=n) * 0.1

    def simulate(th: np.ndarray) -> np.ndarray:
        a = float(th[0])
        return np.concatenate([3.0 + nl - a, np.tanh(0.5) + ns - np.tanh(a)])

    th = np.array([2.9])
    z = simulate(th)
    h = 1e-5
    J = ((simulate(th + h) - z) / h)[:, None]
    d = _fake(simulate(np.zeros(1)), labels, np.zeros((2 * n, 0)), simulate)
    (cv,) = channel_cv(d, [("quad", th, J, z)])
    chan = np.array([c for c, _ in labels])
    expect = lin = 0.0
    for c in ("l", "s"):
        keep = chan != c
        step = -np.linalg.lstsq(J[keep], z[keep], rcond=None)[0]
        zh = simulate(np.clip(th + step, -10.0, 10.0))
        expect += float(zh[~keep] @ zh[~keep])
        zl = z[~keep] + J[~keep] @ step
        lin += float(zl @ zl)
    assert np.isclose(cv, expect)
    assert abs(lin - cv) > 0.5 * cv  # the linearised hold-out is far off: it is not what is used

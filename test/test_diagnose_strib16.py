"""The rival comparison under the joint covariance (rivalfit.joint_rival_scores, session 16, strib16).

Fast and synthetic: the scores against a dense computation, and the case the rule is for - a rival
whose whole advantage is a static offset the model-uncertainty basis U (the touchdown conditions'
error) can make - against a rival that is better in a direction U cannot reach.
"""
from __future__ import annotations

import numpy as np
import pytest

from mars_lander_sim.diagnose.acceptance import cv_chi2, rival_as_good
from mars_lander_sim.diagnose.rivalfit import joint_rival_scores


class _DenseWhitener:
    """C^-1/2 (z w) with C = I + V V^T (V = U w), by eigendecomposition: the reference."""

    def __init__(self, U: np.ndarray, w: np.ndarray) -> None:
        self.w = w
        V = U * w[:, None]
        lam, Q = np.linalg.eigh(np.eye(len(w)) + V @ V.T)
        self.S = Q @ np.diag(lam ** -0.5) @ Q.T

    def white(self, z: np.ndarray) -> np.ndarray:
        return self.S @ (z * (self.w if z.ndim == 1 else self.w[:, None]))


def _setup(n_per: int = 60, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    chan = np.array(["accel"] * n_per + ["pose"] * n_per + ["strokes"] * n_per)
    blocks = np.tile(np.arange(n_per) // 6, 3).astype(float)
    w = rng.uniform(0.5, 1.0, chan.size)
    U = np.zeros((chan.size, 2))
    U[chan == "pose", 0] = 3.0                      # a static height offset of 3 floors (1 sd)
    U[:, 1] = 0.3 * rng.normal(size=chan.size)      # a weak, diffuse second mode
    return chan, blocks, w, U


def test_joint_scores_match_the_dense_covariance() -> None:
    chan, blocks, w, U = _setup()
    rng = np.random.default_rng(5)
    z = rng.normal(size=chan.size)
    J = rng.normal(size=(chan.size, 2))
    held = [z[chan == c] + 0.1 * rng.normal(size=int((chan == c).sum())) for c in np.unique(chan)]
    jw = _DenseWhitener(U, w)
    (c_t, c_c), = joint_rival_scores(jw, U, chan, blocks, cv_chi2, [(J, z)], [held])
    assert c_t == pytest.approx(cv_chi2(jw.white(J), jw.white(z), blocks), rel=1e-12)
    ref = 0.0
    for c, zh in zip(np.unique(chan), held):
        sel = chan == c
        V = U[sel] * w[sel][:, None]
        e = zh * w[sel]
        ref += float(e @ np.linalg.solve(np.eye(int(sel.sum())) + V @ V.T, e))
    assert c_c == pytest.approx(ref, rel=1e-10)


def test_an_offset_the_conditions_make_is_not_a_rival_advantage() -> None:
    """The named model leaves a static pose offset of 6 floors (U's first mode can make it), the rival
    5.4 floors but a worse fit on the strokes: diagonal, the rival holds out as well (better); under
    the joint covariance it is clearly worse. A rival better where U cannot reach stays as good."""
    chan, blocks, w, U = _setup(n_per=400)
    rng = np.random.default_rng(11)
    noise = rng.normal(size=chan.size)
    pose = (chan == "pose").astype(float)
    strokes = chan == "strokes"
    z_named = noise + 6.0 * pose
    z_rival = noise + 5.4 * pose + np.where(strokes, 1.2 * np.sign(rng.normal(size=chan.size)), 0.0)
    J = np.zeros((chan.size, 1))
    J[strokes, 0] = 1e-3                            # a parameter the offset does not move
    held_named = [z_named[chan == c] for c in np.unique(chan)]
    held_rival = [z_rival[chan == c] for c in np.unique(chan)]
    n = chan.size
    jw = _DenseWhitener(U / w[:, None], w)          # U in z units; V = U w: the offset 3 noise floors
    diag = [cv_chi2(J, z_named, blocks), cv_chi2(J, z_rival, blocks)]
    assert diag[1] < diag[0] and rival_as_good(diag[1], diag[0], n)
    (jn_t, jn_c), (jr_t, jr_c) = joint_rival_scores(jw, U / w[:, None], chan, blocks, cv_chi2,
                                                    [(J, z_named), (J, z_rival)], [held_named, held_rival])
    assert not rival_as_good(jr_t, jn_t, n) and not rival_as_good(jr_c, jn_c, n)
    # a rival better on the strokes (where U has only its weak diffuse mode): as good in both forms
    z_better = noise + 6.0 * pose - np.where(strokes, 0.0, 0.0)
    z_named2 = noise + 6.0 * pose + np.where(strokes, 1.2 * np.sign(rng.normal(size=chan.size)), 0.0)
    held_n2 = [z_named2[chan == c] for c in np.unique(chan)]
    held_b = [z_better[chan == c] for c in np.unique(chan)]
    (jn_t, jn_c), (jb_t, jb_c) = joint_rival_scores(jw, U / w[:, None], chan, blocks, cv_chi2,
                                                    [(J, z_named2), (J, z_better)], [held_n2, held_b])
    assert rival_as_good(jb_t, jn_t, n) and rival_as_good(jb_c, jn_c, n)

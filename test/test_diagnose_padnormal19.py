"""The pad-normal scan's template law (fastlaws ``pad_normal``; session 19, dspeed19): its forces are its
numpy hooks' (padnormal.PadNormalElements: a ground-normal box at one pad while it presses, at the CoM,
a body moment about x or y) to the bit, interval by interval, and a whole run on the law (per output interval, no
tail per control period) is the generic (hook, per output interval) run to the bit; and a
late-starting chunk on such laws, no longer fed the nominal's snapshots (fastlaws.unfed), steps the same run.

    python -m pytest test/test_diagnose_padnormal19.py -q --noconftest
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mars_lander_sim.diagnose import fastlaws, padnormal
from mars_lander_sim.diagnose import simchannels as sc
from mars_lander_sim.diagnose.padnormal import PadNormalElements
from lawruns import KEYS, PLANE, cond, rig_cfg, runs, step_both

#: rows (t0 s sim clock, kind, F N or N m): pads 1, 2, 3, 4 (pads 1, 2, 4 press from 45, 69, 7 ms on on this
#: plane; pad 3's box partly before its contact), the CoM force, the two moments, a null row; the last box
#: ends at 0.1075 s (per output interval up to the control period from 0.11 s)
ROWS = np.array([[0.05, 1.0, 500.0], [0.072, 2.0, -900.0], [0.0875, 3.0, 500.0], [0.0123, 4.0, 500.0],
                 [0.03, 5.0, 700.0], [0.04, 6.0, 500.0], [0.061, 7.0, -400.0], [-1.0, 0.0, 0.0]])


def test_the_law_is_known_and_a_subclass_keeps_the_hooks() -> None:
    from mars_lander_sim.diagnose.onset import probed

    assert fastlaws.has_law(PadNormalElements) and not fastlaws.has_law(probed(PadNormalElements))


def test_the_law_equals_its_hook_interval_by_interval() -> None:
    """The hooks stepped on the generic path; at every output interval the compiled law of a second copy
    applied to the same state into arrays of its own: the largest difference (N, N m) is 0, and every
    kind of row reached its full force (the pads only while they press)."""
    peak = np.zeros(len(ROWS))  # per row, the largest |force| (N) or |moment| (N m) the hooks applied

    def largest(st: Any) -> None:
        mag = np.maximum(np.linalg.norm(st.ext_F, axis=1), np.linalg.norm(st.ext_M, axis=1))
        np.maximum(peak, np.maximum(mag, np.linalg.norm(st.ext_pad, axis=2).max(axis=1)), out=peak)

    law, worst, seen = step_both(PadNormalElements, ROWS, largest)
    assert law is not None and law.kind == "pad_normal" and law.pad_consts == (padnormal.ELEM_S, padnormal.PRESS_N)
    assert seen == 400
    np.testing.assert_allclose(peak[:7], np.abs(ROWS[:7, 2]), rtol=1e-12)  # |F n| = |F|: every row acted
    assert peak[7] == 0.0
    assert worst == 0.0


@pytest.mark.parametrize("chunk", [0, 3])
def test_a_run_on_the_law_is_the_hooks_run_to_the_bit(monkeypatch: pytest.MonkeyPatch, chunk: int) -> None:
    """Every trajectory field equal to the bit, on the law (one batch from t = 0, ``chunk`` 0; or chunks of
    3 from the nominal's prefix), the same kernel calls, none of the samples on the hooks."""
    hooks, law = runs(monkeypatch, 0.2, PadNormalElements, ROWS, chunk)
    for key in KEYS:
        np.testing.assert_array_equal(getattr(law[0].traj, key), getattr(hooks[0].traj, key), err_msg=key)
    assert hooks[1].generic_samples == len(ROWS) and law[1].generic_samples == 0
    # per output interval throughout: no tail per control period for this law (fastlaws: a tail moved a
    # template by 1.5 % on seed 294 rec_003 through the kernel's time rounding)
    assert law[1].kernel_calls == hooks[1].kernel_calls
    if chunk == 0:
        assert hooks[1].kernel_calls == 400
    pos = np.asarray(law[0].traj.pos)
    for k in range(7):  # every row moved the lander off the null row's path
        assert np.max(np.abs(pos[k] - pos[7])) > 1e-7, k


def test_a_changed_law_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """The whole-run comparison sees a law whose amplitudes are 1e-9 relative off."""
    real = fastlaws._pad_normal

    def off(t: float, F: Any, nrm: Any, th: Any, *a: Any) -> None:
        th2 = th.copy()
        th2[:, 2] *= 1.0 + 1e-9
        real(t, F, nrm, th2, *a)

    monkeypatch.setattr(fastlaws, "_pad_normal", off)
    hooks, law = runs(monkeypatch, 0.12, PadNormalElements, ROWS)
    assert any(not np.array_equal(getattr(hooks[0].traj, k), getattr(law[0].traj, k)) for k in KEYS)


def test_a_stateless_chunk_is_not_fed_and_its_run_is_the_same(monkeypatch: pytest.MonkeyPatch) -> None:
    """A late-starting chunk on stateless laws skips the feed of the nominal's snapshots (fastlaws.unfed;
    simchannels.FEED_STATELESS) and steps the same run to the bit; a stateful law or a subclass is fed."""
    from mars_lander_sim.diagnose import prefix
    from mars_lander_sim.diagnose.candidates import StrutFriction
    from mars_lander_sim.diagnose.onset import probed

    cfg = rig_cfg(0.2)
    ctx = sc.make_context(cfg, PLANE, len(ROWS))
    assert fastlaws.unfed([PadNormalElements(ROWS, ctx)], len(ROWS))
    assert not fastlaws.unfed([probed(PadNormalElements)(ROWS, ctx)], len(ROWS))
    assert not fastlaws.unfed([StrutFriction(np.array([[300.0, 1000.0]] * len(ROWS)), ctx)], len(ROWS))
    real, feeds = prefix.first_active, [0]

    def counted(*a: Any, **k: Any) -> int:
        feeds[0] += 1
        return real(*a, **k)

    monkeypatch.setattr(prefix, "first_active", counted)
    out = []
    for fed in (True, False):
        monkeypatch.setattr(sc, "FEED_STATELESS", fed)
        feeds[0] = 0
        out.append((sc.run_terms(cfg, cond(), PLANE, [(PadNormalElements, ROWS)], len(ROWS), chunk=3,
                                 parallel=False).traj, feeds[0]))
    assert out[0][1] > 0 and out[1][1] == 0  # chunks started late (fed), and not fed at all
    for key in KEYS:
        np.testing.assert_array_equal(getattr(out[1][0], key), getattr(out[0][0], key), err_msg=key)

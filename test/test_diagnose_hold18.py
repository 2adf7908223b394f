"""The held body force's and the glitch rival's compiled laws (fastlaws ``body_hold``, ``glitch_box``;
session 18, dspeed18): their forces are their numpy hooks' (boxterm.BodyForceHoldTerm,
sensorscan.GlitchRival) to the bit, interval by interval, and a whole run on the law, the tail after
every row's rise (box) stepped per control period with the held (zero) force applied once, is the
generic (hook, per output interval) run to the bit.

    python -m pytest test/test_diagnose_hold18.py -q --noconftest
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mars_lander_sim.diagnose import boxterm, fastlaws
from mars_lander_sim.diagnose.boxterm import BodyForceHoldTerm
from lawruns import KEYS, runs, step_both
from mars_lander_sim.diagnose.padforce import PadTangentBox
from mars_lander_sim.diagnose.sensorscan import GlitchRival

#: rows (F_x, F_y, F_z N, M_x, M_y, M_z N m, t_0 s sim clock, T s): a ramp, a step (T below the edge:
#: the hook's max(T, EDGE_S)), a null row, a late slow rise
ROWS = np.array([[300.0, -120.0, 80.0, 10.0, 50.0, -5.0, 0.021, 0.03],
                 [-250.0, 0.0, 100.0, 0.0, -40.0, 20.0, 0.043, 0.002],
                 [0.0] * 6 + [0.0, 0.1],
                 [0.0, 400.0, -300.0, -60.0, 0.0, 0.0, 0.0123, 0.0817]])
#: the glitch rival's: a 2 ms box, a 50 ms one, a null row (t_0 -1 s, T 0), a late long one
GLITCH = np.array([[400.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.021, 0.002],
                   [0.0, -400.0, 0.0, 0.0, 400.0, 0.0, 0.043, 0.05],
                   [0.0] * 6 + [-1.0, 0.0],
                   [0.0, 400.0, -300.0, -60.0, 0.0, 0.0, 0.0123, 0.0817]])
#: the pad scan's elements (t0 s, leg, F N, dir): legs 1, 2, 4 (both tangent axes), a null row
#: (the pads press, > PRESS_N, from 45, 69 and 7 ms on on this plane)
PAD = np.array([[0.05, 1.0, 300.0, 1.0], [0.072, 2.0, -900.0, 2.0], [-1.0, 0.0, 0.0, 0.0], [0.0123, 4.0, 300.0, 2.0]])
#: (class, rows, law, the largest |force| N (a component: the tangent axes are tilted), the law's kernel calls over 0.2 s in one batch:
#: per interval up to the period after every row's last change, per control period after it)
CASES = [(BodyForceHoldTerm, ROWS, "body_hold", 400.0, 200 + 10), (GlitchRival, GLITCH, "glitch_box", 400.0, 200 + 10),
         (PadTangentBox, PAD, "pad_tangent", 900.0, 200 + 10)]


@pytest.mark.parametrize("cls", [BodyForceHoldTerm, GlitchRival, PadTangentBox], ids=lambda c: c.__name__)
def test_the_law_is_known_and_a_subclass_keeps_the_hooks(cls: type) -> None:
    from mars_lander_sim.diagnose.onset import probed

    assert fastlaws._EDGE_S == boxterm.EDGE_S
    assert fastlaws.has_law(cls) and not fastlaws.has_law(probed(cls))


@pytest.mark.parametrize("cls, rows, kind, top, calls", CASES, ids=lambda c: getattr(c, "__name__", "_"))
def test_the_law_equals_its_hook_interval_by_interval(cls: type, rows: np.ndarray, kind: str, top: float,
                                                      calls: int) -> None:
    """The hook stepped on the generic path; at every output interval the compiled law of a second
    copy applied to the same state into arrays of its own: the largest difference (N, N m) is 0."""
    peak = [0.0]

    def largest(st: Any) -> None:
        peak[0] = max(peak[0], *(float(np.max(np.abs(b))) for b in (st.ext_F, st.ext_M, st.ext_pad)))

    law, worst, seen = step_both(cls, rows, largest)
    assert law is not None and law.kind == kind
    assert seen == 400 and 0.95 * top < peak[0] <= top  # every interval; the largest force reached
    assert worst == 0.0


def test_a_changed_held_law_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """The whole-run comparison below sees a law 1e-9 relative off (the edge moved by that much)."""
    monkeypatch.setattr(fastlaws, "_EDGE_S", boxterm.EDGE_S * (1.0 + 1e-9))
    hooks, law = runs(monkeypatch, 0.12, BodyForceHoldTerm, ROWS)
    assert any(not np.array_equal(getattr(hooks[0].traj, k), getattr(law[0].traj, k)) for k in KEYS)


@pytest.mark.parametrize("chunk", [0, 2])
@pytest.mark.parametrize("cls, rows, kind, top, calls", CASES, ids=lambda c: getattr(c, "__name__", "_"))
def test_a_run_on_the_law_is_the_hooks_run_to_the_bit(monkeypatch: pytest.MonkeyPatch, cls: type, rows: np.ndarray,
                                                      kind: str, top: float, calls: int, chunk: int) -> None:
    """Every trajectory field equal to the bit, on the law with the held (zero) tail per control period
    (one batch from t = 0, ``chunk`` 0; or chunks of 2 from the nominal's prefix), fewer kernel calls."""
    hooks, law = runs(monkeypatch, 0.2, cls, rows, chunk)
    for key in KEYS:
        np.testing.assert_array_equal(getattr(law[0].traj, key), getattr(hooks[0].traj, key), err_msg=key)
    assert hooks[1].generic_samples == 4 and law[1].generic_samples == 0
    if chunk == 0:
        # per output interval up to the last rise's (box's) end (0.0123 + 0.0817 = 0.094 s, the hold's null
        # row 0 + 0.1, the pads' 0.072 + 0.02: the period from 0.10 s), per control period after it; the
        # hooks: 400 intervals
        assert hooks[1].kernel_calls == 400 and law[1].kernel_calls == calls
    else:
        assert law[1].kernel_calls < hooks[1].kernel_calls
    pos = np.asarray(law[0].traj.pos)
    assert np.max(np.abs(pos[0] - pos[2])) > 1e-6 and np.max(np.abs(pos[3] - pos[2])) > 1e-6  # the forces acted

"""Session 7's development effects outside the library (test/outside_dev_effects7.py), the time
hold-out of the decision (diagnose/timeholdout.py: a named term may not spoil the time before the
residual's own onset) and a late step's start in the box scan (detect.BoxHit.t_step).

The slow test diagnoses recordings of ``generate(n, 55, effects=NEW7)`` and asserts what issue 16
asks of an outside effect: never a library name, and where it is answered ``unexplained``, the
right leg first and the onset within 10 ms. What stays open is a strict xfail with its measured
reason.
"""
from __future__ import annotations

import numpy as np
import pytest

import outside_dev_effects7 as dev7
from outside_check import check_outside_case
from mars_lander_sim.core.extensions.plugins import SimContext
from mars_lander_sim.diagnose.timeholdout import judge


def _ctx(n: int = 2) -> SimContext:
    return SimContext(g=3.71, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=n)


def test_session7_effects_are_absent_at_null_and_act_where_they_say() -> None:
    ctx = _ctx()
    pad = np.tile([300.0, 0.0, 5000.0], (2, 4, 1))
    s = {"stroke": np.full((2, 4, 2), 0.004), "pad_force": pad, "t_contact": np.zeros(2),
         "quat": np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)), "pos": np.tile([0.0, 0.0, 1.0], (2, 1))}
    bore = dev7.TaperedBore(np.array([[1e5, 0.005, 3.0], [0.0, 0.005, 3.0]]), ctx)
    assert np.all(bore.strut_force(0.0, s) == 0)
    F = bore.strut_force(1e-3, {**s, "stroke": s["stroke"] + 0.002})     # 1 mm past D_b, compressing at 2 m/s
    assert F[0, 2] == pytest.approx([100.0, 100.0], rel=1e-3) and np.count_nonzero(F) == 2
    F = bore.strut_force(2e-3, {**s, "stroke": s["stroke"] + 0.002})     # at rest: no force
    assert np.all(F == 0)
    ice = dev7.PadIcePatch(np.array([[0.6, 0.03, 2.0], [0.0, 0.03, 2.0]]), ctx)
    assert np.all(ice.pad_force(0.0, s) == 0)                             # lands at t = 0: not yet on the patch
    dF = ice.pad_force(0.04, s)
    assert dF[0, 1] == pytest.approx([-180.0, 0.0, 0.0]) and np.count_nonzero(dF) == 1   # tangential only
    line = dev7.SafetyLineTaut(np.array([[5000.0, 0.05], [0.0, 0.05]]), ctx)
    assert np.all(line.body_wrench(0.0, s)[0] == 0)                       # first contact: z_c = 1 m
    F, M = line.body_wrench(0.05, {**s, "pos": np.tile([0.0, 0.0, 0.93], (2, 1))})
    assert F[0] == pytest.approx([0.0, 0.0, 100.0]) and np.all(F[1] == 0) and np.all(M == 0)
    t = np.arange(0.0, 0.5, 1e-3)
    D = np.tile(np.linspace(0.0, 0.01, 8), (t.size, 1))
    slip = dev7.StrokeCableSlip(np.array([[0.0005, 0.2, 2.0, 1.0], [0.0, 0.2, 2.0, 1.0]]), ctx)
    out = slip.sensor("strokes", t, {"stroke": D}, 0, 0.05)["stroke"]
    diff = out - D
    assert np.all(diff[:, [0, 1, 2, 4, 5, 6, 7]] == 0) and diff[-1, 3] == pytest.approx(-0.0005)
    assert np.all(diff[t < 0.25, 3] == 0) and slip.onset(0) == pytest.approx(0.251, abs=1e-3)
    assert np.array_equal(slip.sensor("strokes", t, {"stroke": D}, 1, 0.05)["stroke"], D)


def _vectors(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, list[str]]:
    t = np.tile(np.arange(-0.01, 0.4, 1e-3), 2)
    groups = ["strokes leg 1"] * (t.size // 2) + ["accel"] * (t.size // 2)
    return t, rng.normal(size=t.size), groups


def test_time_holdout_rejects_a_term_acting_before_the_onset_and_passes_a_local_one() -> None:
    """A term that removes an effect from 100 ms on but moves leg 1's strokes by 1.5 floors from
    touchdown on fails (rise ~ 2 x 110 x 1.1 against 5 sqrt(2 x 110) = 74); the same term acting
    only from 100 ms passes; a pre-onset change the conditions' basis spans passes too; a group whose
    nominal residual is already in excess before the onset (the effect began earlier) does not judge."""
    rng = np.random.default_rng(7)
    t, noise, groups = _vectors(rng)
    leg1 = np.array([g == "strokes leg 1" for g in groups])
    effect = np.where(leg1 & (t >= 0.1), 20.0, 0.0)
    z0 = noise + effect
    early = np.where(leg1 & (t >= 0.0), 1.5, 0.0)
    z_wrong = noise - early                                              # spoils 0-100 ms, explains after
    z_wrong[t >= 0.1] = noise[t >= 0.1]
    rows, worse = judge(z0, z_wrong, None, t, groups, 0.1)
    assert [w["group"] for w in worse] == ["strokes leg 1"] and len(rows) == 2
    z_local = noise.copy()                                               # the effect's own form and time
    assert judge(z0, z_local, None, t, groups, 0.1)[1] == []
    U = early[:, None] / 1.5 * 2.0                                       # a 1-sigma column of 2 floors there
    assert judge(z0, noise - early, U, t, groups, 0.1)[1] == []
    assert judge(z0, z_wrong, None, t, groups, -0.005)[0] == []          # too little time before the onset
    late = z0 + np.where(leg1 & (t >= 0.0), 3.0, 0.0)                    # the effect already acts before t_on:
    rows, worse = judge(late, late - early, None, t, groups, 0.1)        # leg 1 is not quiet there, cannot judge
    assert worse == [] and not rows[0]["quiet"] and rows[1]["quiet"]


def test_time_holdout_does_not_judge_an_onset_within_10_ms_of_touchdown(monkeypatch) -> None:
    """An onset located 5.5 ms after touchdown is the onset's own precision, not an effect that
    starts after touchdown: check 4 passes with a note instead of judging those 5.5 ms; at 12 ms it
    goes on to the residuals (here too few of them, so it says that instead)."""
    from types import SimpleNamespace as NS

    from mars_lander_sim.diagnose import timeholdout, zvector

    monkeypatch.setattr(zvector, "ztimes", lambda d: np.arange(300.0, 300.02, 1e-3))
    d = NS(onset_located_=300.0055, alignment_=NS(t_touch_rec=300.0))
    out = timeholdout.before_onset(d, np.zeros(20), "strut_friction_leg1", np.zeros(2))
    assert out["ok"] and "within the onset's own precision" in out["note"] and out["worse"] == []
    assert out["t_split_after_touchdown_s"] == pytest.approx(0.0055)
    d.onset_located_ = 300.012
    out = timeholdout.before_onset(d, np.zeros(20), "strut_friction_leg1", np.zeros(2))
    assert out["ok"] and out["note"] == "too few residuals before (or after) the onset" and 0 < out["n_pre"] < timeholdout.MIN_PRE


def test_scan_says_a_late_step_starts_late_when_the_ramp_wins_only_against_less_covariance() -> None:
    """A stroke transducer's step of 4 floors at 280 ms on one strut: the ramp to the end from the
    first instant wins the scan (tested without the signal's own slow-error ramp in Sigma, which the
    step's test keeps), so the box's start is -20 ms; the step to the end on the same footing is
    stronger still and its start, 280 ms, is what a scan-only signal takes as its alarm (the
    group's |Z| is left as it was: the detection and its calibrated false-alarm rate are unchanged)."""
    from mars_lander_sim.diagnose.detect import SignalSeries, merge_scan, scan, with_drift

    t = np.arange(-0.05, 1.0, 1e-3)

    def series(amp: float) -> list[SignalSeries]:
        rng = np.random.default_rng(2)
        return with_drift([SignalSeries("strokes", s, t, rng.normal(size=t.size) - amp * (t >= 0.28) * (s == "stroke_4_2"),
                                        np.ones(t.size), np.zeros((t.size, 1))) for s in ("stroke_4_1", "stroke_4_2")], 0.05, 1.0)

    hits = scan(series(4.0), -0.02)
    assert hits[0].t0 < 0.0 and hits[0].t_step == pytest.approx(0.28, abs=0.002) and hits[0].z > 30.0
    m = merge_scan([], hits, t_touch=0.0, detect_threshold=30.0)
    assert m[0].onset < 0.0 and m[0].scan_t_step == pytest.approx(0.28, abs=0.002)
    weak = scan(series(1.0), -0.02)                                      # a box wins outright: no second start
    assert weak[0].t_step is None and weak[0].t0 == pytest.approx(0.28, abs=0.003)


# ------------------------------------------------------------------------------------------ slow
#: recording index of generate(10, 55, effects=NEW7) -> (kind, reason it stays open or None)
_SLOW_CASES: dict[int, tuple[str, str | None]] = {
    2: ("pad_ice_patch", "right kind of answer, wrong leg (measured at 3029d68): the slick pad's own strokes do not "
                         "mismatch (its leg has finished its crush), the body's slide crushes legs 3, 4, 1 further; "
                         "legs [3, 4, 1], onset +17.6 ms"),
    4: ("stroke_cable_slip", None),
    6: ("tapered_bore", None),
    7: ("pad_ice_patch", None),
    8: ("safety_line_taut", "unexplained, onset +57.3 ms (measured at 3029d68): the line's force grows from zero as a "
                            "spring, and the residual's change point is found where it has grown (85 ms against 28 ms)"),
}


@pytest.mark.slow
@pytest.mark.timeout(1200)
@pytest.mark.parametrize("k", sorted(_SLOW_CASES), ids=[f"rec{k:03d}_{_SLOW_CASES[k][0]}" for k in sorted(_SLOW_CASES)])
def test_session7_outside_effect_never_named_right_leg_onset(k: int, tmp_path, request) -> None:
    kind, reason = _SLOW_CASES[k]
    check_outside_case(k, 55, list(dev7.NEW7), kind, reason, tmp_path, request)

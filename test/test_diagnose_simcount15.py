"""The opt-in step counter (simcount.py): what it books, and that counting changes no trajectory."""
from __future__ import annotations

import numpy as np

from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.diagnose import simchannels
from mars_lander_sim.diagnose.candidates import StrutFriction
from mars_lander_sim.diagnose.forcescan import ForceBoxes
from mars_lander_sim.diagnose.simchannels import rig_config, run_terms
from mars_lander_sim.diagnose.simcount import SimCount

ENV = {"environment": {"gravity": 9.81, "engine": False}}
KEYS = ("pos", "quat", "vel", "omega", "stroke", "accel", "pad_force", "alpha_e", "t_contact", "status")


def test_counts_what_each_stage_steps_and_changes_nothing() -> None:
    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.12, 5e-4)
    cond = LandingConditions(v_x=3.0, v_h=0.5)
    fric = np.array([[500.0, 1000.0], [0.0, 0.0], [900.0, 0.0]])
    boxes = np.array([[0.07, 300.0, 0.0], [0.09, 0.0, 300.0], [0.10, 300.0, 0.0], [0.10, 0.0, 300.0]])
    off_f = run_terms(cfg, cond, (0.0, 0.0), [(StrutFriction, fric)], 3)
    off_b = run_terms(cfg, cond, (0.0, 0.0), [(ForceBoxes, boxes)], 4, chunk=2)
    stage = ["friction"]
    with SimCount(lambda: stage[0]) as sc:
        assert simchannels.COUNT is not None
        on_f = run_terms(cfg, cond, (0.0, 0.0), [(StrutFriction, fric)], 3)
        stage[0] = "boxes"
        on_b = run_terms(cfg, cond, (0.0, 0.0), [(ForceBoxes, boxes)], 4, chunk=2)
        stage[0] = "nominal"
        run_terms(cfg, cond, (0.0, 0.0), [], 1)
    assert simchannels.COUNT is None  # off again
    for a, b in ((off_f, on_f), (off_b, on_b)):
        for key in KEYS:
            np.testing.assert_array_equal(getattr(b.traj, key), getattr(a.traj, key))
    f, b, n = sc.tally["friction"], sc.tally["boxes"], sc.tally["nominal"]
    t_end = float(np.asarray(on_f.traj.t)[-1])
    assert (f.batches, f.samples) == (1, 3) and abs(f.sample_s - 3 * t_end) < 1e-9
    # every sample from t = 0: before contact it flew until its first contact
    tc = np.asarray(on_f.traj.t_contact)
    assert abs(f.pre_contact_s - float(tc.sum())) < 1e-9 and f.pre_contact_s > 0
    assert f.fine_steps > 0 and f.kernel_calls == round(t_end / 5e-4)  # one call per output interval
    assert f.generic_samples == 0  # the library's friction takes the compiled law
    # the boxes: two chunks of two, each started from the nominal at its control period (prefix.py)
    assert (b.batches, b.samples, b.sizes) == (2, 4, [2, 2])
    assert 0 < b.sample_s < 4 * t_end - 2 * 2 * 0.06
    # the nominal without terms: one kernel call per control period
    assert n.kernel_calls == round(t_end / 0.01) and n.samples == 1
    # the time past t_read
    past = sc.past(t_end - 0.02)
    assert abs(past["friction"] - 3 * 0.02) < 1e-9 and abs(past["nominal"] - 0.02) < 1e-9
    assert [r.label for r in sc.records] == ["friction", "boxes", "boxes", "nominal"]


def test_rows_without_a_compiled_law_get_chunks_of_their_own() -> None:
    """A row of a term without a compiled law (ThrustTailoff: an engine_thrust hook) no longer puts
    its chunk's other rows on the generic path (simchannels.SEPARATE_GENERIC): they are stepped on
    the compiled laws, each row's trajectory that of the same row in a batch of its own class."""
    from mars_lander_sim.diagnose import fastlaws
    from mars_lander_sim.diagnose.candidates import ThrustTailoff
    from mars_lander_sim.diagnose.simchannels import _chunks

    assert fastlaws.has_law(StrutFriction) and not fastlaws.has_law(ThrustTailoff)
    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.08, 5e-4)
    cond = LandingConditions(v_x=3.0, v_h=0.5)
    tail_null = [p.null for p in ThrustTailoff.params]
    fric = np.array([[500.0, 1000.0], [800.0, 0.0], [0.0, 0.0]])
    tail = np.array([tail_null, tail_null, [p.null + 0.5 * p.scale for p in ThrustTailoff.params]])
    terms = [(ThrustTailoff, tail), (StrutFriction, fric)]
    chunks = _chunks(terms, [tail, fric], 3, 2)
    assert [list(idx) for _, idx in chunks] == [[0, 1], [2]] and [on for on, _ in chunks] == [[False, True], [True, False]]
    stage = ["mixed"]
    with SimCount(lambda: stage[0]) as sc:
        mixed = run_terms(cfg, cond, (0.0, 0.0), terms, 3, chunk=2)
        stage[0] = "alone"
        alone = run_terms(cfg, cond, (0.0, 0.0), [(StrutFriction, fric[:2])], 2, chunk=0)
    assert sc.tally["mixed"].generic_samples == 1 and sc.tally["alone"].generic_samples == 0
    for key in KEYS:
        np.testing.assert_array_equal(getattr(mixed.traj, key)[:2], getattr(alone.traj, key))
    # an all-null chunk carries a term with a compiled law, not the first one
    null = np.array([tail_null] * 2)
    assert [on for on, _ in _chunks([(ThrustTailoff, null), (StrutFriction, np.zeros((2, 2)))],
                                    [null, np.zeros((2, 2))], 2, 2)] == [[False, True]]


def test_a_small_batch_starts_where_its_rows_act_to_the_bit(monkeypatch: object) -> None:
    """PREFIX_SMALL: a batch of one chunk (a late body-force box proposal's rows; a probed row,
    whose log decide.term_onset_rec reads) starts from the nominal's state at the
    control period before its rows act: every trajectory field and the probed term's log (the
    zeros before its box included) are those of the run from t = 0, with fewer sample-seconds."""
    import pytest

    from mars_lander_sim.diagnose.boxpropose import BodyForceBoxTerm
    from mars_lander_sim.diagnose.onset import probed, term_onset

    mp = pytest.MonkeyPatch()
    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.12, 5e-4)
    cond = LandingConditions(v_x=3.0, v_h=0.5)
    box = np.array([[300.0, 0.0, 0.0, 0.0, 50.0, 0.0, 0.055, 0.03],
                    [0.0, -200.0, 100.0, 20.0, 0.0, 0.0, 0.072, 0.02],
                    [0.0] * 6 + [0.0, 0.1]])
    cls = probed(BodyForceBoxTerm)
    runs = {}
    for on in (False, True):
        mp.setattr(simchannels, "PREFIX_SMALL", on)
        with SimCount() as sc:
            runs[on] = (run_terms(cfg, cond, (0.0, 0.0), [(BodyForceBoxTerm, box)], 3),
                        run_terms(cfg, cond, (0.0, 0.0), [(cls, box[1:2])], 1), sc)
    mp.undo()
    for a, b in zip(runs[False][:2], runs[True][:2]):
        for key in KEYS:
            np.testing.assert_array_equal(getattr(b.traj, key), getattr(a.traj, key))
    la, lb = runs[False][1].terms[0].probe_log, runs[True][1].terms[0].probe_log
    assert la.keys() == lb.keys() and all(len(la[h]) == len(lb[h]) for h in la)
    for h in la:
        for (ta, ma), (tb, mb) in zip(la[h], lb[h]):
            assert ta == tb
            np.testing.assert_array_equal(ma, mb)
    assert term_onset(runs[True][1].terms[0], 0) == term_onset(runs[False][1].terms[0], 0) is not None
    full, short = runs[False][2].tally["all"], runs[True][2].tally["all"]
    t_end = float(np.asarray(runs[True][0].traj.t)[-1])
    assert abs(full.sample_s - 4 * t_end) < 1e-9
    assert abs(short.sample_s - (3 * (t_end - 0.05) + t_end - 0.07)) < 1e-9  # from t = 0.05 s and 0.07 s
    assert np.max(np.abs(runs[True][0].traj.pos[0] - runs[True][0].traj.pos[2])) > 1e-5  # the box acted


def test_the_body_force_box_law_is_its_hook_to_the_bit() -> None:
    """fastlaws' law of boxpropose.BodyForceBoxTerm (fastlaws.EXTERNAL): the trajectory of the
    generic path (the term's numpy hook) to the bit, on the compiled law with the tail after every
    box stepped per control period (fewer kernel calls); a subclass (onset.probed's) keeps the hooks."""
    import pytest

    from mars_lander_sim.diagnose import boxpropose, fastlaws
    from mars_lander_sim.diagnose.boxpropose import BodyForceBoxTerm
    from mars_lander_sim.diagnose.onset import probed

    assert fastlaws._EDGE_S == boxpropose.EDGE_S
    assert fastlaws.has_law(BodyForceBoxTerm) and not fastlaws.has_law(probed(BodyForceBoxTerm))
    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.16, 5e-4)
    cond = LandingConditions(v_x=3.0, v_h=0.5)
    box = np.array([[300.0, -120.0, 80.0, 10.0, 50.0, -5.0, 0.021, 0.03],
                    [-250.0, 0.0, 100.0, 0.0, -40.0, 20.0, 0.043, 0.062],
                    [0.0] * 6 + [0.0, 0.1],
                    [0.0, 400.0, -300.0, -60.0, 0.0, 0.0, 0.0123, 0.0117]])
    mp = pytest.MonkeyPatch()
    runs = {}
    for on in (False, True):
        mp.setattr(fastlaws, "ENABLED", on)
        with SimCount() as sc:
            runs[on] = (run_terms(cfg, cond, (0.0, 0.0), [(BodyForceBoxTerm, box)], 4, chunk=0), sc.tally["all"])
    mp.undo()
    for key in KEYS:
        np.testing.assert_array_equal(getattr(runs[True][0].traj, key), getattr(runs[False][0].traj, key))
    hooks, law = runs[False][1], runs[True][1]
    assert hooks.generic_samples == 4 and law.generic_samples == 0
    # per output interval up to the last box's end (0.105 s), per control period after it
    assert hooks.kernel_calls == 320 and law.kernel_calls == 220 + 5
    assert np.max(np.abs(runs[True][0].traj.pos[0] - runs[True][0].traj.pos[2])) > 1e-5  # the boxes acted

"""The diagnosis' speed levers change no trajectory (issue 13): simpool's two processes, the row cache."""
from __future__ import annotations

import numpy as np
import pytest

from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.diagnose import simpool
from mars_lander_sim.diagnose.candidates import MassError, StrutFriction
from mars_lander_sim.diagnose.forcescan import ForceBoxes
from mars_lander_sim.diagnose.simchannels import rig_config, run_terms

ENV = {"environment": {"gravity": 9.81, "engine": False}}
KEYS = ("pos", "quat", "vel", "omega", "stroke", "accel", "pad_force", "alpha_e", "t_contact", "status")


@pytest.fixture
def two_processes() -> object:
    simpool.set_workers(2)
    try:
        yield simpool
    finally:
        simpool.shutdown()
        simpool.set_workers(None)


def test_split_balances_the_cost() -> None:
    mine, theirs = simpool.split([5.0, 1.0, 4.0, 2.0, 2.0])
    assert sorted(mine + theirs) == [0, 1, 2, 3, 4]
    assert abs(sum([5.0, 1.0, 4.0, 2.0, 2.0][i] for i in mine) - sum([5.0, 1.0, 4.0, 2.0, 2.0][i] for i in theirs)) <= 1.0


def test_workers_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(simpool.ENV, "2")
    assert simpool.workers() == 2
    monkeypatch.setenv(simpool.ENV, "x")
    assert simpool.workers() == 1
    simpool.set_workers(3)
    try:
        assert simpool.workers() == 3
    finally:
        simpool.set_workers(None)


def test_two_processes_give_the_serial_trajectories(two_processes: object) -> None:
    """Chunks with terms (from the shared prefix too) and a batch without terms, half of each in
    the spawned worker: the trajectories of the serial run, bit for bit; the worker reports CPU."""
    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.15, 5e-4)
    cond = LandingConditions(v_x=3.0, v_h=1.0, beta_v_deg=30.0)
    boxes = np.array([[0.06, 400.0, 0.0], [0.08, 0.0, 400.0], [0.11, 400.0, 0.0]] + [[-1.0, 0.0, 0.0]] * 3)
    fric = np.array([[0.0, 0.0]] * 3 + [[500.0, 1000.0], [0.0, 0.0], [900.0, 0.0]])
    mass = np.array([[0.0]] * 4 + [[25.0], [0.0]])
    terms = [(ForceBoxes, boxes), (StrutFriction, fric), (MassError, mass)]
    simpool.set_workers(1)
    serial = run_terms(cfg, cond, (0.0, 0.0), terms, 6)
    conds = [LandingConditions(v_x=v, v_h=1.0) for v in (2.8, 3.0, 3.2)]
    serial_list = run_terms(cfg, conds, (0.0, 0.0), [], 3)
    simpool.set_workers(2)
    cpu0 = simpool.worker_cpu_s()
    both = run_terms(cfg, cond, (0.0, 0.0), terms, 6)
    both_list = run_terms(cfg, conds, (0.0, 0.0), [], 3)
    for a, b in ((serial, both), (serial_list, both_list)):
        for key in KEYS:
            np.testing.assert_array_equal(getattr(b.traj, key), getattr(a.traj, key))
        np.testing.assert_array_equal(b.t_touch, a.t_touch)
    assert [t.theta.shape[0] for t in both.terms] == [6, 6, 6]
    assert np.max(np.abs(serial.traj.stroke[3] - serial.traj.stroke[4])) > 1e-4  # the terms acted
    assert simpool.worker_cpu_s() > cpu0  # the worker stepped its share


def test_a_term_the_worker_cannot_take_is_stepped_here(two_processes: object) -> None:
    """A term class defined in a function does not pickle: its chunks run in this process."""

    class LocalFriction(StrutFriction):
        name = "local_friction"

    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.1, 5e-4)
    cond = LandingConditions(v_x=3.0)
    th = np.array([[400.0, 0.0], [0.0, 0.0], [800.0, 100.0], [0.0, 0.0]])
    simpool.set_workers(1)
    ref = run_terms(cfg, cond, (0.0, 0.0), [(LocalFriction, th)], 4)
    simpool.set_workers(2)
    got = run_terms(cfg, cond, (0.0, 0.0), [(LocalFriction, th)], 4)
    np.testing.assert_array_equal(got.traj.stroke, ref.traj.stroke)


def test_row_starts_probes_only_terms_of_rows_still_to_start() -> None:
    """prefix.row_starts skips the hooks of terms whose rows have all started: the same starts as
    probing every hook on every snapshot (a row that never acts, rows at null, two terms)."""
    from mars_lander_sim.diagnose import prefix
    from mars_lander_sim.diagnose import simchannels as sc
    from mars_lander_sim.diagnose.simchannels import make_context

    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.12, 5e-4)
    cond = LandingConditions(v_x=3.0, v_h=1.0)
    nom = sc._nominal(cfg, cond, (0.0, 0.0))
    boxes = np.array([[0.03, 400.0, 0.0], [5.0, 0.0, 400.0], [-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.09, 0.0, 400.0]])
    fric = np.array([[0.0, 0.0], [0.0, 0.0], [600.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    ctx = make_context(cfg, (0.0, 0.0), 5)

    def fresh() -> list[object]:
        return [ForceBoxes(boxes, ctx), StrutFriction(fric, ctx)]

    got = prefix.row_starts(nom, fresh(), 5)
    terms, want = fresh(), np.full(5, len(nom.snaps))
    for j, s in enumerate(nom.snaps):  # every hook on every snapshot
        hit = prefix._rows_hit(terms, prefix._tiled(s, 5), 5)
        want[hit & (want == len(nom.snaps))] = j
    np.testing.assert_array_equal(got, want)
    assert got[0] == 60 and got[4] == 180 and 0 < got[2] < 60  # boxes at 30, 90 ms; friction at contact
    assert got[1] == got[3] == len(nom.snaps)  # a box after the end; every term at null


def test_a_row_does_not_depend_on_its_batch() -> None:
    """What the session-8 caches rest on (fitting.Diagnoser._batch_z, _run; uncertainty.conditions_batch):
    a row simulated alone and the same row inside a batch of others (chunked, from the shared
    prefix) give the same trajectory to the bit; so do a list-of-conditions batch's rows and
    each condition simulated alone."""
    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.12, 5e-4)
    cond = LandingConditions(v_x=3.0, v_h=1.0)
    fric = np.array([[0.0, 0.0], [700.0, 300.0], [0.0, 0.0], [300.0, 0.0]])
    boxes = np.array([[0.05, 400.0, 0.0], [-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    batch = run_terms(cfg, cond, (0.0, 0.0), [(StrutFriction, fric), (ForceBoxes, boxes)], 4, chunk=2)
    alone = run_terms(cfg, cond, (0.0, 0.0), [(StrutFriction, fric[1:2])], 1)
    for key in KEYS:
        np.testing.assert_array_equal(getattr(batch.traj, key)[1], getattr(alone.traj, key)[0])
    assert np.max(np.abs(batch.traj.stroke[1] - batch.traj.stroke[2])) > 1e-4  # the friction acted
    conds = [LandingConditions(v_x=v, v_h=1.0) for v in (2.8, 3.0)]
    both = run_terms(cfg, conds, (0.0, 0.0), [], 2)
    one = run_terms(cfg, conds[1], (0.0, 0.0), [], 1)
    for key in KEYS:
        np.testing.assert_array_equal(getattr(both.traj, key)[1], getattr(one.traj, key)[0])


def test_batch_z_simulates_a_row_once() -> None:
    """Diagnoser._batch_z's cache: a row repeated (in one call or a later one) is simulated once,
    its vector handed out as a copy; the same parameters in the exact config form are another
    row; without the cache (before the fit's inputs are fixed) every row is simulated."""
    from mars_lander_sim.diagnose.fitting import Diagnoser

    d = Diagnoser()
    simulated: list[tuple[str, tuple[float, ...]]] = []

    def fake(rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
        simulated.extend((nm, tuple(th)) for nm, th in rows)
        return [np.array([len(simulated) - len(rows) + i, float(th[0])]) for i, (nm, th) in enumerate(rows)]

    d._batch_z_sim = fake  # type: ignore[method-assign]
    d.config_form_ = set()
    d._zcache = None
    d._batch_z([("a", np.array([1.0])), ("a", np.array([1.0]))])
    assert len(simulated) == 2  # no cache yet
    d._zcache = {}
    simulated.clear()
    z1 = d._batch_z([("a", np.array([1.0])), ("b", np.array([1.0])), ("a", np.array([1.0]))])
    assert simulated == [("a", (1.0,)), ("b", (1.0,))]
    np.testing.assert_array_equal(z1[0], z1[2])
    z1[0][:] = -5.0  # a caller's change does not reach the cache
    z2 = d._batch_z([("a", np.array([1.0])), ("a", np.array([1.0 + 1e-15]))])
    assert simulated[2:] == [("a", (1.0 + 1e-15,))]
    assert z2[0][0] == 0.0 and z2[0][1] == 1.0
    d.config_form_ = {"a"}
    d._batch_z([("a", np.array([1.0]))])
    assert simulated[3:] == [("a", (1.0,))]  # the exact form is another row

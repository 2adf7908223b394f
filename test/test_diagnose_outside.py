"""Effects written outside the library, as a user would, through the plug-in API (issue 16).

Three truth effects the candidate library has no term for: a time-limited horizontal body-force
pulse, a one-leg gear change (an elastic spring in parallel with that leg's struts) and a
one-pad soil change (that pad's normal force scaled). The diagnosis must answer "unexplained"
(never a library name), with the right leg first for the leg-local ones and the onset of the
pulse within 10 ms. The slow tests run them; the benchmark takes them too:
``mars-lander diagnose-benchmark --truth-effect test.test_diagnose_outside:TimedPulse ...``
(with the repository on PYTHONPATH).
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import yaml

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect


class TimedPulse(TruthEffect):
    """A horizontal body-force pulse F = P (cos psi, sin psi, 0) (world, N) for 100 ms, from 30 ms
    after first contact (a rig guide rail snagging)."""

    name = "timed_pulse"
    answer = "unexplained"
    params = (Param("P", "N", 100.0, 400.0, 150.0), Param("psi", "rad", 0.0, 6.3, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([150.0, rng.uniform(0.0, 2 * np.pi)])

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        tc = np.asarray(s["t_contact"], dtype=float)
        on = (t >= tc + 0.03) & (t < tc + 0.13)
        F = np.zeros((self.ctx.n_samples, 3))
        F[:, 0] = np.where(on, self.p("P") * np.cos(self.p("psi")), 0.0)
        F[:, 1] = np.where(on, self.p("P") * np.sin(self.p("psi")), 0.0)
        self.log(t, np.where(on, self.p("P"), 0.0))
        return F, np.zeros_like(F)


class OneLegGearSpring(TruthEffect):
    """One leg's gear is stiffer: an elastic force k D along each of its struts (N, D the stroke, m)."""

    name = "one_leg_gear_spring"
    answer = "unexplained"
    params = (Param("k", "N/m", 0.0, 4e5, 1e5), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(1.5e5, 3e5), float(rng.integers(1, 5))])

    @classmethod
    def leg_for(cls, theta_row: np.ndarray) -> int:
        return int(theta_row[1])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        D = np.asarray(s["stroke"], dtype=float)
        F = self.p("k")[:, None, None] * D
        mask = np.zeros(F.shape[:2])
        mask[np.arange(F.shape[0]), np.maximum(self.theta[:, 1].astype(int), 1) - 1] = 1.0
        F = F * mask[..., None]
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class OnePadSoil(TruthEffect):
    """One footpad lands on softer soil: its normal contact force is scaled by (1 + s) (s < 0)."""

    name = "one_pad_soil"
    answer = "unexplained"
    params = (Param("s", "1", -0.6, 0.0, 0.3), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(-0.5, -0.3), float(rng.integers(1, 5))])

    @classmethod
    def leg_for(cls, theta_row: np.ndarray) -> int:
        return int(theta_row[1])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        fn = np.maximum(np.asarray(s["pad_force"], dtype=float) @ n, 0.0)
        mask = np.zeros(fn.shape)
        mask[np.arange(fn.shape[0]), np.maximum(self.theta[:, 1].astype(int), 1) - 1] = 1.0
        dF = (self.p("s")[:, None] * fn * mask)[..., None] * n
        self.log(t, np.abs(dF).max(axis=(1, 2)))
        return dF


class LatePulse(TruthEffect):
    """A horizontal body-force pulse F = P (cos psi, sin psi, 0) (world, N) of length L (s) from
    t_s after first contact (s): a snag well after touchdown, at an instant no grid is aligned to."""

    name = "late_pulse"
    answer = "unexplained"
    params = (Param("P", "N", 100.0, 1000.0, 300.0), Param("psi", "rad", 0.0, 6.3, 1.0),
              Param("t_s", "s", 0.0, 0.4, 0.1), Param("L", "s", 0.0, 0.3, 0.1))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(300.0, 600.0), rng.uniform(0.0, 2 * np.pi), rng.uniform(0.08, 0.25),
                         rng.uniform(0.04, 0.2)])

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        tc = np.asarray(s["t_contact"], dtype=float)
        on = (t >= tc + self.p("t_s")) & (t < tc + self.p("t_s") + self.p("L"))
        F = np.zeros((self.ctx.n_samples, 3))
        F[:, 0] = np.where(on, self.p("P") * np.cos(self.p("psi")), 0.0)
        F[:, 1] = np.where(on, self.p("P") * np.sin(self.p("psi")), 0.0)
        self.log(t, np.where(on, self.p("P"), 0.0))
        return F, np.zeros_like(F)


class OneStrutSpring(TruthEffect):
    """One secondary strut (of two) of one leg is stiffer: an elastic force k D along it alone (N)."""

    name = "one_strut_spring"
    answer = "unexplained"
    params = (Param("k", "N/m", 0.0, 6e5, 1e5), Param("leg", "1", 1.0, 4.0, 1.0), Param("strut", "1", 0.0, 1.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(2e5, 4e5), float(rng.integers(1, 5)), float(rng.integers(0, 2))])

    @classmethod
    def leg_for(cls, theta_row: np.ndarray) -> int:
        return int(theta_row[1])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        D = np.asarray(s["stroke"], dtype=float)
        mask = np.zeros(D.shape)
        idx = np.arange(D.shape[0])
        mask[idx, np.maximum(self.theta[:, 1].astype(int), 1) - 1, self.theta[:, 2].astype(int)] = 1.0
        F = self.p("k")[:, None, None] * D * mask
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


OUTSIDE = (TimedPulse, OneLegGearSpring, OnePadSoil, LatePulse, OneStrutSpring)


#: What remains open (issue 16), measured: name -> reason (strict xfail). The one-pad soil change
#: (seed 31, recording 1) was named pad_friction_leg4 before the rival local forms (acceptance.py);
#: it is now unexplained on leg 4 (the rival soil_stiffness_leg4 holds out better: CV chi^2 18992
#: against 23158). Measured at commit bcfe438: one_pad_soil, one_strut_spring and timed_pulse pass.
#: (session 11: the late pulse is located within 10 ms now, -2.8 ms: diagnose/accelbox.py; its entry
#: removed, the strict xfail had turned into an XPASS)
_KNOWN_OPEN: dict[str, str] = {}


@pytest.mark.slow
@pytest.mark.timeout(900)  # one full diagnosis: 1-4 min on the shared 2-core machine
@pytest.mark.parametrize("effect", [
    pytest.param(c, id=c.name, marks=[pytest.mark.xfail(strict=True, reason=_KNOWN_OPEN[c.name])]
                 if c.name in _KNOWN_OPEN else []) for c in OUTSIDE])
def test_outside_effect_is_unexplained_never_misnamed(effect, tmp_path) -> None:
    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.fitting import Diagnoser
    from mars_lander_sim.diagnose.locate import legs_involved

    key = yaml.safe_load(generate(2, 31, tmp_path, effects=[effect]).read_text())
    e = key["recordings"][1]
    d = Diagnoser().fit(tmp_path / e["bag"])
    assert d.verdict_ in ("unexplained", "none"), d.report()  # never a library name
    if d.verdict_ == "unexplained":
        if e.get("leg") is not None:
            assert legs_involved(d.mismatches_)[0] == e["leg"], d.report()
        sp = d.sparse_ or {}
        assert (sp.get("status") == "proposed") == ((sp.get("share_out_of_sample") or 0.0) >= 0.5)
    if effect is LatePulse:  # starts well after contact: detected, and its own onset within 10 ms
        assert d.verdict_ == "unexplained" and d.onset_ is not None, d.report()
        assert abs(d.onset_ - e["onset_recording_s"]) <= 0.010, (d.onset_, e["onset_recording_s"], d.force_scan_)


def test_outside_effects_are_absent_at_null_and_leg_local() -> None:
    from mars_lander_sim.core.extensions.plugins import SimContext

    ctx = SimContext(g=9.81, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=2)
    s = {"stroke": np.full((2, 4, 2), 0.01), "pad_force": np.tile([0.0, 0.0, 5000.0], (2, 4, 1))}
    spring = OneLegGearSpring(np.array([[2e5, 2.0], [0.0, 0.0]]), ctx).strut_force(0.0, s)
    assert np.all(spring[0, 1] == 2e3) and np.all(spring[0, [0, 2, 3]] == 0) and np.all(spring[1] == 0)
    soil = OnePadSoil(np.array([[-0.4, 3.0], [0.0, 0.0]]), ctx).pad_force(0.0, s)
    assert soil[0, 2, 2] == pytest.approx(-2000.0) and np.all(soil[0, [0, 1, 3]] == 0) and np.all(soil[1] == 0)
    strut = OneStrutSpring(np.array([[3e5, 4.0, 1.0], [0.0, 1.0, 0.0]]), ctx).strut_force(0.0, s)
    assert strut[0, 3, 1] == pytest.approx(3e3) and np.count_nonzero(strut) == 1
    late = LatePulse(np.array([[400.0, 0.0, 0.1, 0.05], [0.0, 0.0, 0.1, 0.05]]), ctx)
    for t, on in ((0.09, False), (0.11, True), (0.16, False)):
        F, M = late.body_wrench(t, {"t_contact": np.zeros(2)})
        assert F[0, 0] == pytest.approx(400.0 if on else 0.0) and np.all(F[1] == 0) and np.all(M == 0)


def test_development_effects_are_absent_at_null_and_act_where_they_say() -> None:
    """The four development kinds of test/outside_dev_effects.py (session 5): zero at their null
    parameters, and each acts on its own leg, pad or channel only."""
    import outside_dev_effects as dev

    from mars_lander_sim.core.extensions.plugins import SimContext

    ctx = SimContext(g=3.71, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=2)
    s = {"stroke": np.full((2, 4, 2), 0.01), "pad_force": np.tile([0.0, 0.0, 5000.0], (2, 4, 1)), "t_contact": np.zeros(2)}
    st = dev.HingeStiction(np.array([[3000.0, 2.0], [0.0, 1.0]]), ctx)
    st.strut_force(0.0, s)
    F = st.strut_force(1e-3, {**s, "stroke": np.full((2, 4, 2), 0.01) + 1e-5})  # 10 mm/s: the stiction holds
    assert np.all(F[0, 1] > 2500.0) and np.all(F[0, [0, 2, 3]] == 0) and np.all(F[1] == 0)
    F = st.strut_force(2e-3, {**s, "stroke": np.full((2, 4, 2), 0.01) + 1e-3})  # 1 m/s: it slides freely
    assert np.all(np.abs(F) < 1.0)
    rock = dev.RockFacePad(np.array([[0.2, 0.0, 3.0], [0.0, 0.0, 1.0]]), ctx).pad_force(0.0, s)
    assert rock[0, 2, 0] == pytest.approx(1000.0) and np.count_nonzero(rock) == 1
    gust = dev.LateGust(np.array([[400.0, 0.0, 0.2, 0.1], [0.0, 0.0, 0.0, 0.0]]), ctx)
    assert gust.body_wrench(0.25, s)[0][0, 0] == pytest.approx(400.0) and np.all(gust.body_wrench(0.25, s)[0][1] == 0)
    assert np.all(gust.body_wrench(0.1, s)[0] == 0) and np.all(gust.body_wrench(0.0, s)[0] == 0)
    t = np.arange(0.0, 0.3, 1e-3)
    f = np.column_stack([np.zeros(t.size), np.zeros(t.size), np.where(t > 0.1, 30.0, 3.7)])
    mount = dev.AccelCrossMount(np.array([[0.1, 60.0, 0.05, 1.0], [0.0, 60.0, 0.05, 0.0]]), ctx)
    out = mount.sensor("accel", t, {"f": f}, 0, 0.1)["f"]
    assert np.abs(out[:, 1]).max() > 1.0 and np.all(out[:, [0, 2]] == f[:, [0, 2]])  # rings on y only
    assert np.allclose(mount.sensor("accel", t, {"f": f}, 1, 0.1)["f"], f)
    assert mount.sensor("pose", t, {"f": f}, 0, 0.1)["f"] is f

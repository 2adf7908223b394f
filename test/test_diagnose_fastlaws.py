"""The compiled fast path of the library terms' laws (diagnose/fastlaws.py) against their hooks.

Every term with a compiled law is stepped on the generic path (snapshot + numpy hooks) while a
second copy of the term, through its compiled law, is applied to the same state at every output
interval: the forces must agree to round-off (a test that fails if a law is changed on one side
only). Whole trajectories of both paths must agree too, and any other extension (a plug-in)
must take the generic path.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.extensions.plugins import Param, Term
from mars_lander_sim.diagnose import candidates as C
from mars_lander_sim.diagnose import fastlaws, forcescan, sensors
from mars_lander_sim.diagnose import simchannels as sc

PLANE = (0.05, 0.3)  # rad: a tilted plane, so that every normal component is exercised


def _cfg(t_end: float = 0.35, engine: bool = False) -> Any:
    return sc.rig_config(load_lander_config(), {"environment": {"gravity": 9.81, "engine": engine}},
                         5e-5, 5e-4, t_end, 5e-4)


def _cond() -> LandingConditions:
    return LandingConditions(v_x=3.0, v_h=0.8, theta_y_deg=3.0, omega_x_dps=4.0)


def _rows(cls: type[Term], n: int) -> np.ndarray:
    """n parameter rows between 0.3 and 1.3 of each parameter's scale (shape parameters at their null
    plus a spread), so that the rows differ."""
    rows = np.empty((n, len(cls.params)))
    for j, p in enumerate(cls.params):
        if p.null != 0.0:
            rows[:, j] = p.null * (1.0 + 0.1 * np.arange(n) / max(n - 1, 1))
        else:
            rows[:, j] = p.scale * (0.3 + np.arange(n) / max(n - 1, 1))
    if cls is forcescan.ForceBoxes:
        rows = np.column_stack([0.02 + 0.01 * np.arange(n), np.full(n, 400.0), np.linspace(-300, 300, n)])
    return np.clip(rows, [p.lo for p in cls.params], [p.hi for p in cls.params])


FAST = [C.StrutFriction, C.SoilNoRebound, C.PropellantSlosh, C.ComOffset, C.ThrusterMisalignment,
        C.BufferRodSpringback, C.PadFrictionOffset, C.SoilStiffnessScale, C.MassError, sensors.GearSpring,
        sensors.StrutBindPast, forcescan.ForceBoxes, sensors.STRUT_FRICTION_LEG[2], sensors.PAD_FRICTION_LEG[0],
        sensors.PAD_SOIL_LEG[1], sensors.GEAR_SPRING_LEG[3], sensors.STRUT_BIND_LEG[0]]


class _Proxy:
    """The Stepper's state arrays with extension inputs of its own (where a law adds)."""

    def __init__(self, st: Any) -> None:
        for name in ("dmax", "out", "k_out", "pv", "al", "q", "w", "n"):
            setattr(self, name, getattr(st, name))
        self.ext_F = np.zeros_like(st.ext_F)
        self.ext_M = np.zeros_like(st.ext_M)
        self.ext_pad = np.zeros_like(st.ext_pad)
        self.ext_strut = np.zeros_like(st.ext_strut)


def _shadowed_run(cls: type[Term], n: int = 3) -> tuple[float, float]:
    """Step cls on the generic path, its compiled law on the same state beside it; (largest force
    difference, largest force) over every interval and input, N or N m."""
    cfg = _cfg(engine=cls is C.ThrusterMisalignment)  # (the rig has no engine: a flight's for that term)
    ctx = sc.make_context(cfg, PLANE, n)
    theta = _rows(cls, n)
    st = sc._stepper_class()(cfg, sc._batch_of([_cond()] * n), sc._plane_surface(PLANE), np.zeros((n, 2)),
                             thrusters_on=False, extensions=[cls(theta, ctx)], t_end=cfg.sim.t_end)
    st._laws = None  # the generic path
    shadow = cls(theta, ctx)
    laws: list[Any] = []
    worst = [0.0, 0.0]
    generic = st._apply_extensions

    def both() -> None:
        generic()
        if not laws:
            law = fastlaws._make(shadow, st)
            assert law is not None, f"{cls.__name__} has no compiled law"
            laws.append(law)
        px = _Proxy(st)
        k = st.k_out - 1
        acc = st._specific_force(st.out["accel"][:, k].copy(), st.q.copy(), st.out["engine"][:, k].copy())
        laws[0].apply(px, st.t, acc)
        for a, b in ((px.ext_F, st.ext_F), (px.ext_M, st.ext_M), (px.ext_pad, st.ext_pad), (px.ext_strut, st.ext_strut)):
            worst[0] = max(worst[0], float(np.max(np.abs(a - b))))
            worst[1] = max(worst[1], float(np.max(np.abs(b))))

    st._apply_extensions = both
    zero = np.zeros((n, 10))
    while not st.done:
        st.advance(zero)
    return worst[0], worst[1]


@pytest.mark.parametrize("cls", FAST, ids=lambda c: c.__name__)
def test_compiled_law_equals_the_hook(cls: type[Term]) -> None:
    diff, peak = _shadowed_run(cls)
    assert peak > 0.1, f"{cls.__name__}: the term never acted (peak {peak} N)"
    assert diff <= 1e-12 * max(peak, 1.0), f"{cls.__name__}: compiled law off by {diff} (peak {peak})"


def test_a_changed_law_is_caught() -> None:
    """The comparison above fails when the compiled law differs from the hook (here by 1e-9 relative)."""
    class Off(C.SoilStiffnessScale):
        def pad_force(self, t: float, s: dict[str, Any]) -> Any:
            return super().pad_force(t, s) * (1.0 + 1e-9)

    real = fastlaws._make

    def make(ext: Any, st: Any) -> Any:
        ext.__class__ = C.SoilStiffnessScale  # the shadow's compiled law is the library's
        return real(ext, st)

    fastlaws._make = make
    try:
        diff, peak = _shadowed_run(Off)
    finally:
        fastlaws._make = real
    assert diff > 1e-12 * peak


@pytest.mark.parametrize("terms", [[C.StrutFriction, C.PropellantSlosh], [forcescan.ForceBoxes],
                                   [sensors.PAD_FRICTION_LEG[1], C.ComOffset, C.MassError]],
                         ids=["friction+slosh", "boxes", "pad_leg2+com+mass"])
def test_whole_runs_agree(terms: list[type[Term]], monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = _cfg()
    n = 3
    rows = [(cls, _rows(cls, n)) for cls in terms]
    fast = sc.run_chunk(cfg, [_cond()] * n, PLANE, rows, 0)
    monkeypatch.setattr(fastlaws, "ENABLED", False)
    slow = sc.run_chunk(cfg, [_cond()] * n, PLANE, rows, 0)
    for key in ("pos", "vel", "quat", "omega", "stroke", "pad_force", "accel"):
        a, b = np.asarray(getattr(fast, key)), np.asarray(getattr(slow, key))
        scale = max(float(np.max(np.abs(b))), 1e-3)
        # round-off of a law (1e-17..1e-13 relative, above) grows through the contact to ~1e-8 of
        # a channel's scale (measured: pad_force 6e-5 N of 1e4 N with strut friction)
        assert np.max(np.abs(a - b)) <= 1e-7 * scale, key


class _Plugin(Term):
    """A user's term (not the library's): F_W = (F, 0, 0) N."""

    name = "plugin_push"
    params = (Param("F", "N", -1e3, 1e3, 100.0),)

    def body_wrench(self, t: float, s: dict[str, Any]) -> Any:
        F = np.zeros((self.ctx.n_samples, 3))
        F[:, 0] = self.theta[:, 0]
        return F, np.zeros_like(F)


class _Sub(C.StrutFriction):
    """A plug-in subclass of a library term: its hook may differ, so it is the generic path's."""


@pytest.mark.parametrize("cls", [_Plugin, _Sub], ids=["plugin", "subclass"])
def test_plugins_take_the_generic_path(cls: type[Term]) -> None:
    cfg = _cfg(0.05)
    ctx = sc.make_context(cfg, PLANE, 2)
    exts = [C.MassError(np.ones((2, 1)), ctx), cls(np.ones((2, len(cls.params))), ctx)]
    st = sc._stepper_class()(cfg, sc._batch_of([_cond()] * 2), sc._plane_surface(PLANE), np.zeros((2, 2)),
                             thrusters_on=False, extensions=exts, t_end=cfg.sim.t_end)
    assert fastlaws.laws_for(st) is None
    st.advance(np.zeros((2, 10)))
    assert st._laws is None and st._hooks is not None  # stepped through the hooks
    only_lib = sc._stepper_class()(cfg, sc._batch_of([_cond()] * 2), sc._plane_surface(PLANE), np.zeros((2, 2)),
                                   thrusters_on=False, extensions=exts[:1], t_end=cfg.sim.t_end)
    only_lib.advance(np.zeros((2, 10)))
    assert only_lib._laws is not None and len(only_lib._laws) == 1


def test_force_boxes_tail_per_period_is_exact(monkeypatch: pytest.MonkeyPatch) -> None:
    """After the last box of a chunk ends, the rest is stepped per control period: every output of
    the trajectory equals the per-interval (generic) run's to the bit, with fewer kernel calls."""
    from mars_lander_sim.core.model import kernel as K

    cfg = _cfg()
    n = 4
    rows: list[tuple[type[Term], Any]] = [(forcescan.ForceBoxes, np.column_stack([0.03 + 0.01 * np.arange(n), np.full(n, 400.0),
                                                     np.linspace(-400, 400, n)]))]
    calls = [0]
    real = K.advance

    def counted(*a: Any) -> Any:
        calls[0] += 1
        return real(*a)

    monkeypatch.setattr(K, "advance", counted)
    fast = sc.run_chunk(cfg, [_cond()] * n, PLANE, rows, 0)
    n_fast, calls[0] = calls[0], 0
    monkeypatch.setattr(fastlaws, "ENABLED", False)
    slow = sc.run_chunk(cfg, [_cond()] * n, PLANE, rows, 0)
    assert n_fast < calls[0] // 2, (n_fast, calls[0])
    from dataclasses import fields
    for f in fields(slow):
        a, b = getattr(fast, f.name), getattr(slow, f.name)
        if isinstance(b, np.ndarray):
            assert np.array_equal(a, b), f.name
    assert not np.array_equal(np.asarray(slow.pos)[0], np.asarray(slow.pos)[-1])  # the boxes acted


def test_the_box_length_is_the_force_scan_s() -> None:
    assert fastlaws._ELEM_S == forcescan.ELEM_S
    assert all(vars(cls).get("fast_law") in fastlaws.KINDS for cls in FAST)

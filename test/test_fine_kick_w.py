"""The fine step with the gear's stiff modes implicit, sim.fine_scheme: sdirk2w (core/model/kick.py
`w_gear`; docs/performance.md, "The fine step, session 10"): the stage rule on a stiff gear, its
mean forces, its slot, the return mapping of the hinge's and the struts' laws on one gear of the
lander (test/w_gear_rig.py; docs/performance.md, "The return mapping, session 11"), and on the
table4-1 drop its ledger, its order and its stability at a step where the explicit gear diverges."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.model.geometry import build_geometry
from test_kernel_switches import _drop  # the table4-1 drop with config updates, 1.5 s

S_DIR = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
#: the first call of kick.w_gear from Python compiles it (1-2 CPU min; several minutes of wall time on
#: this shared machine): outside pytest.ini's 120 s
COMPILES = pytest.mark.timeout(900)
#: w_gear's law arguments with the return mapping off (the forms at the middle of the step throughout)
NO_LAWS = ((False, 0.0, (0.0, 0.0), 0.0, (0.0, 0.0), (1.0, 1.0, False, 1.0, 1.0), (1.0, 1.0, False, 1.0, 0.0, 1.0),
            (0.0, 0.0)), np.zeros(3), np.zeros(3))


def _step(k: float, m: float, dt: float, z: float, v: float) -> tuple[float, float]:
    """One sdirk2w step of a footpad (m kg) on a vertical bar of stiffness k (N/m) to a fixed rod
    tip, no damping, nothing else (z m from the bar's rest length, v m/s): the kernel's drift to
    the middle, the bar force there, w_gear, its correction and the second half-drift."""
    from mars_lander_sim.core.model.kick import w_gear

    zm = z + 0.5 * dt * v
    fp = -k * zm  # N, on the pad along +z (the bar is along jb = e_z)
    out = w_gear(np.zeros((4, 4)), dt, m, 1.0, (0.0, 0.0, 1.0, 0.0), k, 0.0, fp, v, S_DIR, (0.0, 0.0), (0.0, 0.0),
                 (0.0, 0.0), (0.0, 0.0), (0.0,) * 6, np.zeros((3, 3)), (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0.0, fp,
                 0.0, (0.0, 0.0, v, 0.0), (0.0, 0.0, v), *NO_LAWS)
    return zm + out[6] + 0.5 * dt * out[2], out[2]


@COMPILES
def test_stage_rule_is_second_order_and_l_stable() -> None:
    """On m z'' = -k z the step's local error falls ~8x per halving (omega dt 0.1-0.4: second order),
    at omega dt = 3 (beyond the explicit limit 2) 2000 steps do not gain energy, and at omega dt =
    1e4 one step removes > 99.9 % of it (L-stable: the stiff bar's transient is damped, not rung)."""
    m, k, z0, v0 = 4.0, 2.0e7, 1e-4, -0.5  # kg, N/m, m, m/s
    om = math.sqrt(k / m)
    e = []
    for dt in (0.4 / om, 0.2 / om, 0.1 / om):
        z, v = _step(k, m, dt, z0, v0)
        e.append(abs(z - (z0 * math.cos(om * dt) + v0 / om * math.sin(om * dt)))
                 + abs(v - (v0 * math.cos(om * dt) - z0 * om * math.sin(om * dt))) / om)
    assert 6.0 < e[0] / e[1] < 10.0 and 6.0 < e[1] / e[2] < 10.0
    energy0 = 0.5 * m * v0 ** 2 + 0.5 * k * z0 ** 2
    z, v = z0, v0
    for _ in range(2000):
        z, v = _step(k, m, 3.0 / om, z, v)
    assert 0.5 * m * v ** 2 + 0.5 * k * z ** 2 <= energy0
    z, v = _step(k, m, 1e4 / om, z0, v0)
    assert 0.5 * m * v ** 2 + 0.5 * k * z ** 2 < 1e-3 * energy0


@COMPILES
def test_mean_forces_are_what_moved_the_gear() -> None:
    """The step's mean element forces that w_gear returns (bar, struts, soil, hinge: what the body
    and the work ledger receive) reproduce the gear's momentum change M (Y_2 - y) / dt to 1e-9 on a
    random gear with every element loaded, the body moving and the rod coupled to the bar."""
    from mars_lander_sim.core.model.kick import w_gear

    rng = np.random.default_rng(7)
    mp, Jr, dt = 4.0, 0.3, 4e-4
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    jb = (u[0], u[1], u[2], -0.4)
    s = [rng.normal(size=3) for _ in range(2)]
    s_dir = tuple(tuple(x / np.linalg.norm(x)) for x in s)
    B = rng.normal(size=(3, 3))
    C = B @ B.T * 1e4 + np.eye(3) * 1e5  # N s/m, the soil's damping-friction
    Q = rng.normal(size=(3, 3))
    Sm = Q @ Q.T * 1e5  # N/m, its tangent stiffness
    Sc = (Sm[0, 0], Sm[0, 1], Sm[0, 2], Sm[1, 1], Sm[1, 2], Sm[2, 2])
    fp, fs, Mtr, weight = 3.0e3, (2.0e3, -5.0e2), 1.2e3, np.array([0.0, 0.0, -14.9])
    Fs = (1e2, -3e2, 4e3)
    y, e = (0.3, -0.2, -2.0, 1.5), (0.31, -0.19, -1.9)
    F = fp * u + fs[0] * np.array(s_dir[0]) + fs[1] * np.array(s_dir[1]) + weight
    cr, krt = 30.0, 4e4
    F3 = fp * jb[3] - Mtr - cr * y[3]
    out = w_gear(np.zeros((4, 4)), dt, mp, Jr, jb, 2e7, 1.4e3, fp, -1.7, s_dir, fs, (7e6, 3e6), (5e2, 8e2), (-1.2, 0.4),
                 Sc, C, Fs, krt, cr, Mtr, F[0], F[1], F[2], F3, y, e, *NO_LAWS)
    x = np.array(out[:4])
    fpm, fsm0, fsm1 = out[8:11]
    soil = np.array(out[11:14])
    Mh = out[14]
    pad = fpm * u + fsm0 * np.array(s_dir[0]) + fsm1 * np.array(s_dir[1]) + weight + soil
    np.testing.assert_allclose(mp * (x[:3] - np.array(y[:3])) / dt, pad, rtol=1e-9, atol=1e-9 * np.abs(pad).max())
    assert Jr * (x[3] - y[3]) / dt == pytest.approx(fpm * jb[3] - Mh, rel=1e-9, abs=1e-6)
    assert abs(x[2] - y[2]) > 0.01  # the step did move the gear


def test_sdirk2w_fills_its_slot() -> None:
    """sim.fine_scheme sdirk2w is slot 62's value 3 (euler 0, verlet 1, sdirk2 2)."""
    from mars_lander_sim.core.model.forces import P_VERLET
    from mars_lander_sim.core.model.params import fill

    cfg = load_lander_config().with_updates(**{"sim.fine_scheme": "sdirk2w"})
    assert fill(cfg, build_geometry(cfg), True, 0.1)[P_VERLET] == 3.0


def test_sdirk2w_drop_ledger_and_order() -> None:
    """On the table4-1 drop the sdirk2w step's work ledger closes to 2e-5 of the initial kinetic
    energy (euler's: 1.6e-4 at 5e-5 s) at 2e-4 and 1e-4 s, and halving its step moves the largest
    crush > 3x less each time (2e-4 -> 1e-4 -> 5e-5 s: a second-order step's changes fall ~4x, a
    first-order one's ~2x; fine_kick_order.py at 1.6 ms outputs: crush errors 0.98 / 0.17 / 0.005 mm)."""
    crush = []
    for dt in (2e-4, 1e-4, 5e-5):
        st, cond = _drop({"sim.dt_impact": dt, "sim.fine_scheme": "sdirk2w"})
        ke0 = 0.5 * st.geo.m_total * (cond.v_x ** 2 + cond.v_h ** 2)
        if dt > 5e-5:
            assert abs(st.energy_ledger()["residual"][0]) < 2e-5 * ke0
        crush.append(float(st.dmax.max()))
    assert abs(crush[0] - crush[1]) > 3.0 * abs(crush[1] - crush[2]) > 0.0


def test_sdirk2w_is_stable_where_the_explicit_gear_diverges() -> None:
    """At dt_impact 4e-4 s (omega dt ~ 1.7 for the rod / bar mode) euler's drop crushes the strut to
    its end (> 100 mm, the explicit limit); sdirk2w's lands within 3 mm of its own 5e-5 s crush
    (fine_kick_order.py: 1.2-1.5 mm from the
    converged crush at 2 / 1.6 ms outputs) with its ledger within 1e-3 of the initial kinetic energy (2 ms outputs)."""
    out = {"sim.output_dt": 2e-3, "sim.dt_impact": 4e-4}
    eu, _ = _drop({**out, "sim.fine_scheme": "euler"})
    assert eu.dmax.max() > 0.1
    w4, cond = _drop({**out, "sim.fine_scheme": "sdirk2w"})
    w0, _ = _drop({**out, "sim.dt_impact": 5e-5, "sim.fine_scheme": "sdirk2w"})
    assert abs(w4.dmax.max() - w0.dmax.max()) < 3e-3
    ke0 = 0.5 * w4.geo.m_total * (cond.v_x ** 2 + cond.v_h ** 2)
    assert abs(w4.energy_ledger()["residual"][0]) < 1e-3 * ke0


def _rig_errors(rig: object, T: float, dts: tuple[float, ...], rm: bool) -> tuple[list[dict[str, float]], list[float]]:
    """The rig's end-state errors (w_gear_rig.state_error) against symplectic Euler at 1e-7 s and 2e-7 s,
    Richardson-extrapolated (its own error there: < 3e-8 m, rad), at each step of dts, and the
    plastic work (J) of each run."""
    from w_gear_rig import state_error

    r1, r2 = rig.euler(T, 1e-7), rig.euler(T, 2e-7)  # type: ignore[attr-defined]
    ref = {k: 2.0 * np.asarray(r1[k]) - np.asarray(r2[k]) for k in ("p", "a", "alp", "dmax", "W_plastic")}
    errs, wpl = [], []
    for dt in dts:
        x = rig.sdirk2w(T, dt, rm)  # type: ignore[attr-defined]
        errs.append(state_error(x, ref))
        wpl.append(x["W_plastic"] - float(ref["W_plastic"]))
    return errs, wpl


@COMPILES
def test_return_mapping_yield_onset_mid_step_converges() -> None:
    """One gear (leg 0, footpad held by a soil spring, the body coming down at 2 m/s) through its
    rod's yield onset (at ~1.75 ms, inside a step at each of 2e-4, 1e-4, 5e-5 s) to 3 ms, mid-yield:
    with the return mapping the plastic angle and the struts' crush converge with order >= 1.5
    (measured 3.2 / 2.7 and 2.1 / 2.5), and the plastic work sum M dalpha_p is within 0.1 % of the
    reference's (measured 0.04 %); without it (the states taken at the middle of the step, session 10)
    both are first order (0.98 / 1.00, 1.10 / 1.06) and the plastic work is 8 % short at 2e-4 s."""
    from w_gear_rig import Rig

    rig = Rig()
    dts = (2e-4, 1e-4, 5e-5)
    for rm in (True, False):
        errs, wpl = _rig_errors(rig, 3e-3, dts, rm)
        for key in ("alp", "dmax"):
            orders = [math.log2(errs[k][key] / errs[k + 1][key]) for k in range(2)]
            if rm:
                assert min(orders) >= 1.5, (key, orders)
            else:
                assert max(orders) < 1.3, (key, orders)
        w_ref = rig.euler(3e-3, 1e-7)["W_plastic"]
        if rm:
            assert max(abs(w) for w in wpl) < 1e-3 * w_ref
        else:
            assert abs(wpl[0]) > 0.05 * w_ref


@COMPILES
def test_return_mapping_keeps_the_momentum_balance_and_the_ledger() -> None:
    """On the gear rig loaded and unloaded (the body stops between 2 and 4 ms; the footpad dug in:
    the struts crush too), at 2e-4 and 1e-4 s: the return mapping re-solves some stages (the
    velocities differ from the session-10 step's on those), the step's mean element forces still
    are the gear's momentum change (1e-9), and the hinge's work in the kernel's ledger equals the
    stored elastic energy + the plastic work + the damping's within 0.5 % of the work (the damping
    from the ledger's mean rates, the plastic work from the reference)."""
    from w_gear_rig import Rig

    rig = Rig(tb=2e-3, kh_soil=1e7, vb=-3.0)
    T = 8e-3
    ref = rig.euler(T, 1e-7)
    for dt in (2e-4, 1e-4):
        x = rig.sdirk2w(T, dt, True, check=True)
        assert x["n_mapped"] > 0
        assert x["resid"] < 1e-9
        balance = x["W_rod"] - rig.elastic_energy(x) - x["W_damp"] - ref["W_plastic"]
        assert abs(balance) < 5e-3 * x["W_rod"], balance

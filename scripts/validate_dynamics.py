#!/usr/bin/env python3
"""Print the dynamics validation figures of docs/validation.md: step convergence, the
work-energy ledger, a conservative drop, static sinkage (Eq. 2), tipping and the thruster effect.

    python scripts/validate_dynamics.py
    python scripts/validate_dynamics.py --par impact_friction=1 --impact-scale 4   # a candidate step

--par NAME=VALUE sets a kernel slot (core/model/params.py) in every run; --impact-scale F multiplies
the fine step sim.dt_impact of every run (the halving check halves the scaled step).
"""
from __future__ import annotations

import argparse

import numpy as np

from mars_lander_sim.core import stepper as stepper_module

from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.criteria import observations
from mars_lander_sim.core.landing import setup_landing
from mars_lander_sim.core.stepper import Stepper
from mars_lander_sim.core.simulate import simulate
from mars_lander_terrain.surface import PlaneSurface

NAMES = ("L_min mm", "H_min mm", "aE deg", "D_S mm", "A m/s2", "psi deg")
SCALE = np.array([1e3, 1e3, np.rad2deg(1), 1e3, 1.0, np.rad2deg(1)])


def obs_vec(o):
    return np.array([o.l_min[0], o.h_min[0], o.alpha_e_max[0], o.d_s_max[0], o.a_max[0], o.psi[0]]) * SCALE


def run_stepper(st):
    while not st.done:
        st.advance(np.zeros((st.n, 10)))
    return st


def _patch_params(slots: dict[str, float], impact_scale: float) -> None:
    """Every Stepper's parameter vector with the given slots set and the fine step scaled."""
    from mars_lander_sim.core.model.params import SLOT

    orig = stepper_module._params

    def params(cfg, geo, thrusters_on):  # type: ignore[no-untyped-def]
        par = orig(cfg, geo, thrusters_on)
        for name, val in slots.items():
            par[SLOT[name]] = val
        par[SLOT["dt_impact"]] *= impact_scale
        return par

    stepper_module._params = params  # type: ignore[assignment]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--par", action="append", default=[], metavar="NAME=VALUE", help="set a kernel slot")
    ap.add_argument("--impact-scale", type=float, default=1.0, help="factor on sim.dt_impact (kernel slot)")
    a = ap.parse_args()
    if a.par or a.impact_scale != 1.0:
        _patch_params({k: float(v) for k, v in (x.split("=") for x in a.par)}, a.impact_scale)
        print(f"kernel slots {a.par}, dt_impact x {a.impact_scale:g}")
    print("== convergence: observations at (dt_impact, dt) and at half of both")
    for name in ("table4-1", "table4-2", "hard-tip"):
        s = setup_landing(name)
        rows = []
        for f in (1.0, 0.5):
            c = s.cfg.with_updates(**{"sim.dt": s.cfg.sim.dt * f, "sim.dt_impact": s.cfg.sim.dt_impact * f})
            rows.append(obs_vec(observations(simulate(c, s.conditions, s.surface, thrusters_on=False), s.surface, c)))
        a, b = rows
        print(f"{name:9s} " + "  ".join(f"{n} {x:.3f}->{y:.3f} ({100 * abs(y - x) / max(abs(y), 1e-12):.2f} %)"
                                        for n, x, y in zip(NAMES, a, b)))
    print("== work-energy ledger (J), thrusters off, 4 s")
    for name in ("table4-1", "table4-2", "hard-tip"):
        s = setup_landing(name)
        st = run_stepper(Stepper(s.cfg, s.conditions, s.surface, thrusters_on=False, t_end=4.0))
        L = {k: float(v[0]) for k, v in st.energy_ledger().items()}
        ke0 = 0.5 * st.geo.m_total * (s.conditions.v_x**2 + s.conditions.v_h**2)
        print(f"{name:9s} E0 {L['E0']:.1f} = E {L['E']:.1f} + struts {L['struts']:.1f} + rods {L['rods']:.1f} "
              f"+ primary {L['primary']:.1f} + soil {L['soil']:.1f} - engine {L['engine']:.1f}; "
              f"residual {L['residual']:.2f} J = {100 * L['residual'] / ke0:.3f} % of KE0 {ke0:.0f} J")
    for gear in ({"sim.integrator": "explicit", "sim.dt": 2e-4}, {}):
        cfg = load_lander_config().with_updates(**{
            "main_engine.thrust_to_weight": 0.0, "contact.C_n": 0.0, "contact.mu": 0.0, "contact.c_t": 0.0,
            "secondary_strut.rigid": True, "buffer_rod.rigid": True, "secondary_strut.structural_damping_ratio": 0.0,
            "primary_strut.damping_ratio": 0.0, "buffer_rod.damping_ratio": 0.0, **gear})
        st = run_stepper(Stepper(cfg, LandingConditions(v_x=2.0), PlaneSurface(0, 0), thrusters_on=False, t_end=3.0))
        ke0 = 0.5 * st.geo.m_total * 4.0
        print(f"conservative 2 m/s drop, 3 s, {cfg.sim.integrator} gear after the impact (dt {cfg.sim.dt:g} s): "
              f"energy residual {st.energy_ledger()['residual'][0]:.2f} J = "
              f"{100 * st.energy_ledger()['residual'][0] / ke0:.3f} % of KE0")
    cfg = load_lander_config().with_updates(**{"main_engine.thrust_to_weight": 0.0, "sim.initial_clearance": 0.0,
                                               "contact.C_n": 2.0e4})
    st = run_stepper(Stepper(cfg, LandingConditions(), PlaneSurface(0, 0), thrusters_on=False, t_end=4.0))
    c = cfg.contact
    d = (st.geo.m_total * cfg.planet.gravity / (4 * c.K)) ** (1 / c.eps)
    print(f"static sinkage: analytic (m g / 4K)^(1/eps) = {d * 1e3:.2f} mm, simulated {(-st.p[0, :, 2] * 1e3).round(2)} mm")
    for name in ("slow", "tip-over", "near-tip"):
        s = setup_landing(name)
        for on in ((False, True) if name == "near-tip" else (False,)):
            o = observations(simulate(s.cfg, s.conditions, s.surface, thrusters_on=on), s.surface, s.cfg)
            print(f"{name:9s} thrusters {'on ' if on else 'off'}: " + "  ".join(
                f"{n} {x:.2f}" for n, x in zip(NAMES, obs_vec(o))) + f"  -> {o.failure[0]}")


if __name__ == "__main__":
    main()

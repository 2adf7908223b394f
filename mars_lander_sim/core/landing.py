"""One landing, as a user asks for it, run in-process.

The landing itself is a `LandingSpec` (core/landing_spec.py, the one landing type): the CLI
(`mars-lander land`, `mars-lander graph`), the dynamics node, bag evaluation and the campaign's
re-run command all resolve their single landing through ``LandingSpec.resolve``, so that a case
name means the same thing everywhere. ``setup_landing`` is that resolver under its older name;
``run_landing`` simulates a spec with the paper's GNC law or a given controller.
"""

from __future__ import annotations

from typing import Any

from mars_lander_sim.core.criteria import Observations, observations
from mars_lander_sim.core.landing_spec import LandingSpec, make_surface
from mars_lander_sim.core.simulate import simulate
from mars_lander_sim.core.protocols import Controller
from mars_lander_sim.core.trajectory import Trajectory

__all__ = ["LandingSpec", "make_surface", "run_landing", "setup_landing"]


def setup_landing(case_name: str | None = None, overrides: dict[str, Any] | None = None,
                  conditions: dict[str, float] | None = None, terrain: str = "plane",
                  site: tuple[float, float] | None = None, thrusters: bool | None = None,
                  config_path: str | None = None, extensions_path: str | None = None,
                  t_end: float | None = None) -> LandingSpec:
    """``LandingSpec.resolve`` with the positional order of the former ``setup_landing``."""
    return LandingSpec.resolve(case_name, conditions, overrides=overrides, terrain=terrain, site=site,
                               thrusters=thrusters, config=config_path, extensions=extensions_path,
                               t_end=t_end)


def run_landing(spec: LandingSpec, t_end: float | None = None,
                controller: Controller | None = None) -> tuple[Trajectory, Observations]:
    """Simulate ``spec`` in-process (``t_end`` s overrides the spec's) with ``controller``
    (default: the paper's GNC law, Eq. 3-4, when the spec's thrusters are on); the trajectory
    and the six observations."""
    surface = spec.surface
    traj = simulate(spec.cfg, spec.conditions, surface, spec.site_xy[None, :], controller=controller,
                    thrusters_on=spec.thrusters_on, t_end=t_end or spec.t_end,
                    extensions=spec.build_extensions(1))
    return traj, observations(traj, surface, spec.cfg)

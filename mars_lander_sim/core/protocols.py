"""The typed seams of the physics core: what the stepper, the criteria and their callers accept.

* :class:`Surface` - the ground (heights and outward normals, world ENU, m); the terrain core's
  protocol, re-exported here so the core's signatures name it.
* :class:`Controller` - the attitude controller the stepper's caller drives (Eq. 3-4 or a GNC
  team's own): called once per control period, returns ten thrusts (N).
* The model-extension hooks (docs/contracts.md, "Model extensions"): an extension implements
  any subset; the stepper asks ``isinstance(ext, BodyWrenchHook)`` etc. (runtime-checkable
  protocols) instead of probing names.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from mars_lander_terrain.surface import Surface

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
#: the read-only state view an extension hook gets: ``Stepper.snapshot()`` keys, shape (N, ...)
StateView = Mapping[str, NDArray[np.generic]]

__all__ = ["BodyWrenchHook", "BoolArray", "Controller", "EngineThrustHook", "Extension", "FloatArray",
           "PadForceHook", "StateView", "StrutForceHook", "Surface"]


@runtime_checkable
class Controller(Protocol):
    """Thrust command of the ten attitude thrusters (A1, A2, B1..B8), N, shape (N, 10), each >= 0.

    ``attitude`` (N, 3) = (theta_X, theta_Y, theta_Z), rad; ``rates`` (N, 3) = (omega_X, omega_Y,
    omega_Z), rad/s; ``active`` (N,) True inside the 2 s window after main-engine cut-off.
    """

    def __call__(self, t: float, attitude: FloatArray, rates: FloatArray, active: BoolArray) -> FloatArray: ...


@runtime_checkable
class BodyWrenchHook(Protocol):
    def body_wrench(self, t: float, s: StateView) -> tuple[FloatArray, FloatArray]:
        """(N, 3) force, world, N, and (N, 3) moment, body, N m, on the main body at its CoM."""
        ...


@runtime_checkable
class PadForceHook(Protocol):
    def pad_force(self, t: float, s: StateView) -> FloatArray:
        """(N, 4, 3) extra force on each footpad, world, N."""
        ...


@runtime_checkable
class StrutForceHook(Protocol):
    def strut_force(self, t: float, s: StateView) -> FloatArray:
        """(N, 4, 2) extra axial force along each secondary strut, N, + resisting compression."""
        ...


@runtime_checkable
class EngineThrustHook(Protocol):
    def engine_thrust(self, t: float, s: StateView, nominal: FloatArray) -> FloatArray:
        """(N,) main-engine thrust replacing ``nominal`` (N,), N."""
        ...


#: a model extension: any object implementing one or more of the hooks above
Extension = BodyWrenchHook | PadForceHook | StrutForceHook | EngineThrustHook

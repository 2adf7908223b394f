"""Plug-in API shared by candidate physics terms and truth effects (docs/diagnose.md, "Plug-ins").

A term is a class with

* ``name`` (str, unique), ``params`` (tuple of :class:`Param`: name, unit, bounds, scale),
* ``__init__(self, theta, ctx)`` where ``theta`` is an array (N, k) of parameters, one row per
  simulated sample (a whole candidate grid runs as one batch), and ``ctx`` a :class:`SimContext`,
* any of the model-extension hooks of docs/contracts.md (``body_wrench``, ``pad_force``,
  ``strut_force``, ``engine_thrust``), vectorised over the N samples,
* optionally ``config_update(cfg, theta_row) -> cfg`` for terms that are plain config changes
  (then the hooks may be absent; such a term cannot be batched and runs one sample at a time),
* optionally the **sensor hook** ``sensor(channel, t, raw, k, t_touch) -> raw``: it acts on what
  one recorded channel reads, not on the physics (a mount resonance, a scale factor or
  misalignment, an inter-channel delay, a drifting bias). ``channel`` is the profile's channel
  name ("accel", "strokes", "pose", "imu", "touchdown"), ``t`` (T,) the sample times (s, sim
  clock), ``raw`` the channel's noiseless raw arrays by key (e.g. ``{"f": (T, 3)}`` m/s^2, body
  axes), ``k`` the sample index of the batch, ``t_touch`` that sample's first-contact time (s,
  sim clock). Return the raw arrays as the sensor reports them (a new dict; return ``raw``
  unchanged for other channels). A term with only this hook is *sensor-only*
  (:func:`is_sensor_only`): the diagnosis evaluates it on the nominal simulation without
  re-simulating.

All parameters zero (or ``Param.null``) must mean "no effect".

A user adds a term without editing the project, either by an entry point in the group
``mars_lander.candidates`` / ``mars_lander.truth_effects`` (``name = pkg.module:Class``), or by a
dotted path ``pkg.module:Class`` given to ``--candidate`` / ``--truth-effect`` or to the Python
API (:func:`load_term`).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.common.errors import DiagnoseError

FloatArray = NDArray[np.float64]

CANDIDATE_GROUP = "mars_lander.candidates"
TRUTH_GROUP = "mars_lander.truth_effects"


@dataclass(frozen=True)
class Param:
    """One parameter of a term: name, unit, bounds (lo, hi), typical scale, value meaning 'absent'.

    ``grid`` (optional) marks a *shape* parameter for the coarse search (docs/diagnose.md, step 4):
    0 (default) = an ordinary parameter; n > 1 = search n values over [lo, hi] (geometric when
    lo > 0 and hi/lo > 5) while the term's ordinary parameters are solved linearly at each value;
    1 = hold at ``null`` during the coarse search (refined only by the local fit).

    ``attainable`` (optional): the bounds the physics itself can take exactly, not only approach
    (an accelerometer read wholly through its mount: accel_mount's a = 1). A fit resting on such a
    bound is an answer, not a sign that the data want another term (the decision's check 8,
    diagnose/bounds.py, skips it as it skips ``null``).
    """

    name: str
    unit: str
    lo: float
    hi: float
    scale: float
    null: float = 0.0
    grid: int = 0
    attainable: tuple[float, ...] = ()


@dataclass
class SimContext:
    """What a term needs to know about the model it extends (SI units).

    Attributes:
        g: gravity magnitude, m/s^2.  mass: main-body mass, kg.
        normal: upward unit normal (3,) of the landing plane (world).
        n_samples: N.  cfg: the LanderConfig (read only).  extra: free-form.
    """

    g: float
    mass: float
    normal: FloatArray
    n_samples: int
    cfg: Any = None
    extra: dict[str, Any] = field(default_factory=dict)


class Term:
    """Base class of candidate terms and truth effects (see the module docstring)."""

    name: str = "term"
    params: tuple[Param, ...] = ()

    def __init__(self, theta: Any, ctx: SimContext) -> None:
        th = np.atleast_2d(np.asarray(theta, dtype=float))
        if th.shape != (ctx.n_samples, len(self.params)):
            raise DiagnoseError(
                f"term {self.name}: parameters of shape {th.shape}, expected ({ctx.n_samples}, {len(self.params)})")
        self.theta = th
        self.ctx = ctx
        self._hist: dict[str, tuple[float, FloatArray, FloatArray]] = {}
        self._tlast: dict[str, float] = {}

    def p(self, name: str) -> FloatArray:
        """Column (N,) of parameter ``name``."""
        for i, prm in enumerate(self.params):
            if prm.name == name:
                return self.theta[:, i]
        raise DiagnoseError(f"term {self.name} has no parameter {name!r}")

    def rate(self, key: str, t: float, value: FloatArray) -> FloatArray:
        """Backward-difference time derivative of ``value`` (unit/s), tracked per key across steps.

        Called more than once at the same ``t`` it returns the same rate (sub-stage safe).
        """
        prev = self._hist.get(key)
        if prev is None:
            self._hist[key] = (t, value.copy(), np.zeros_like(value))
            return np.zeros_like(value)
        t0, v0, r0 = prev
        if t - t0 <= 1e-12:
            return r0
        r = (value - v0) / (t - t0)
        self._hist[key] = (t, value.copy(), r)
        return r

    def step_dt(self, key: str, t: float) -> float:
        """Time since the previous call with ``key`` (s); 0 on the first call or at the same t."""
        prev = self._tlast.get(key)
        self._tlast[key] = t
        return 0.0 if prev is None else max(0.0, t - prev)

    @classmethod
    def describe(cls) -> str:
        """First paragraph of the docstring (the equation is in the rest)."""
        return (cls.__doc__ or cls.name).strip().split("\n\n")[0].replace("\n", " ")


#: The physics hooks of docs/contracts.md (a term with none of them and no tracked point only
#: changes what the sensors read).
PHYSICS_HOOKS = ("body_wrench", "pad_force", "strut_force", "engine_thrust", "tracked_point", "config_update")


def is_sensor_only(cls: type) -> bool:
    """True when a term class has the sensor hook and no physics hook (module docstring)."""
    return callable(getattr(cls, "sensor", None)) and not any(callable(getattr(cls, h, None)) for h in PHYSICS_HOOKS)


def load_term(spec: str) -> type[Term]:
    """Import ``pkg.module:Class`` and check that it is a term class."""
    if ":" not in spec:
        raise DiagnoseError(f"plug-in {spec!r} is not a dotted path of the form 'pkg.module:Class'")
    mod_name, _, attr = spec.partition(":")
    try:
        obj = getattr(importlib.import_module(mod_name), attr)
    except (ImportError, AttributeError) as err:
        raise DiagnoseError(f"cannot load plug-in {spec!r}: {err}") from err
    if not (isinstance(obj, type) and hasattr(obj, "params") and hasattr(obj, "name")):
        raise DiagnoseError(f"plug-in {spec!r} is not a term class (needs name, params, __init__(theta, ctx))")
    return obj


def entry_point_terms(group: str) -> dict[str, type[Term]]:
    """Terms registered by installed distributions under entry-point ``group``."""
    out: dict[str, type[Term]] = {}
    for ep in metadata.entry_points(group=group):
        out[ep.name] = load_term(ep.value)
    return out

"""When a fitted term acts: its onset, measured by probing its hooks during one re-simulation.

The located mismatch (locate.py) starts where the residual rises above the noise, which lags
the physics by the time an effect needs to build up a detectable signal (measured on the
benchmark's config-change effects: 20-40 ms). Once a term is named, the model itself says when
its contribution begins: ``probed(cls)`` wraps every model-extension hook of any term class
(built-in or plug-in, unchanged) and records the magnitude of what it returns per time instant:

* ``body_wrench``: |F| (N) and |M| (N m) as two components;
* ``pad_force``: sum over the legs of |dF| (N); ``strut_force``: sum of |dF| (N);
* ``engine_thrust``: |T - T_nominal| (N).

The onset is the first instant at which any component exceeds ``fraction`` (5 %) of its own
peak: the same rule the answer key uses for the truth effects (truth.TruthEffect.onset). A
term that only changes what is tracked (``tracked_point``) or a config change has no hook to
probe; its onset is then unknown (None) and the located onset stands.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import FloatArray, Term

HOOKS = ("body_wrench", "pad_force", "strut_force", "engine_thrust")


def _magnitudes(hook: str, out: Any, args: tuple[Any, ...]) -> FloatArray:
    """Components (N, c) of the magnitude of one hook's return value."""
    if hook == "body_wrench":
        F, M = out
        return np.column_stack([np.linalg.norm(np.asarray(F, dtype=float), axis=-1),
                                np.linalg.norm(np.asarray(M, dtype=float), axis=-1)])
    if hook == "engine_thrust":
        return np.abs(np.asarray(out, dtype=float) - np.asarray(args[-1], dtype=float))[:, None]
    a = np.abs(np.asarray(out, dtype=float))
    if hook == "pad_force":
        a = np.linalg.norm(a, axis=-1)
    return a.reshape(a.shape[0], -1).sum(axis=1)[:, None]


def probed(cls: type[Term]) -> type[Term]:
    """A subclass of ``cls`` whose hooks log their magnitudes in ``self.probe_log``."""

    def wrap(hook: str) -> Any:
        inner = getattr(cls, hook)

        def method(self: Any, t: float, *args: Any) -> Any:
            out = inner(self, t, *args)
            log = self.__dict__.setdefault("probe_log", {}).setdefault(hook, [])
            mag = _magnitudes(hook, out, args)
            if log and log[-1][0] >= t:
                log[-1] = (t, np.maximum(log[-1][1], mag))
            else:
                log.append((t, mag))
            return out

        method.__name__ = hook
        return method

    body = {h: wrap(h) for h in HOOKS if callable(getattr(cls, h, None))}
    return type(f"Probed{cls.__name__}", (cls,), body)


def term_onset(term: Any, k: int = 0, fraction: float = 0.05) -> float | None:
    """First time (s, sim clock) any logged component of sample k exceeds ``fraction`` of its peak."""
    best: float | None = None
    for rows in getattr(term, "probe_log", {}).values():
        t = np.array([r[0] for r in rows])
        m = np.stack([r[1][k] for r in rows])  # (T, c)
        for j in range(m.shape[1]):
            peak = float(m[:, j].max())
            if peak <= 0.0 or not np.isfinite(peak):
                continue
            t0 = float(t[np.argmax(m[:, j] > fraction * peak)])
            best = t0 if best is None else min(best, t0)
    return best

"""Trajectory: the recorded time histories of N landings (arrays over samples and time).

Channels and units are those of docs/contracts.md. A Trajectory comes from the in-process
stepper or from a bag (mars_lander_sim.ros.bagio); `mars_lander_sim.core.criteria.observations`
evaluates either the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.core.config import LanderConfig
from mars_lander_sim.common.frames import FloatArray

PHASE_DESCENT, PHASE_CONTACT, PHASE_SHUTDOWN_COMMANDED, PHASE_ENGINE_OFF, PHASE_THRUSTERS_DONE, PHASE_AT_REST = range(6)
PHASE_NAMES = ("descent", "contact", "shutdown commanded", "engine off", "thrusters done", "at rest")


@dataclass
class Trajectory:
    """Time histories: N samples, T output instants (docs/contracts.md for each channel)."""

    t: FloatArray            # (T,) s
    pos: FloatArray          # (N,T,3) main-body CoM, world m
    quat: FloatArray         # (N,T,4) body->world, xyzw
    vel: FloatArray          # (N,T,3) world m/s
    omega: FloatArray        # (N,T,3) body rad/s
    accel: FloatArray        # (N,T,3) main-body acceleration, world m/s^2
    stroke: FloatArray       # (N,T,4,2) secondary-strut crush D_S, m
    alpha_e: FloatArray      # (N,T,4) buffer-rod angle, rad
    shift_e: FloatArray      # (N,T,4) buffer-rod axial shift, m
    pad_pos: FloatArray      # (N,T,4,3) footpad sole centres, world m
    pad_force: FloatArray    # (N,T,4,3) soil force on each footpad, world N
    engine: FloatArray       # (N,T) main-engine thrust, N
    thrust: FloatArray       # (N,T,10) applied attitude thrusts, N
    phase: NDArray[np.uint8]  # (N,T) phase codes
    t_contact: FloatArray    # (N,) first-contact time, s (inf: none)
    status: NDArray[np.int64]  # (N,) 0 running/ended, 1 at rest (stopped), 2 tipped, 3 diverged
    sites: FloatArray        # (N,2) landing site, world m
    out_of_patch: Any = None     # (N,) bool, a footpad left its terrain patch
    nozzle_body: FloatArray = field(default_factory=lambda: np.zeros(3))  # nozzle exit in the body frame, m
    nozzle_radius: float = 0.2   # m
    m_body: float = 902.0        # kg
    m_pad: float = 4.0           # kg

    @property
    def n(self) -> int:
        return int(self.pos.shape[0])

    def sample(self, k: int) -> "Trajectory":
        """The trajectory of sample k as a batch of one."""
        kw: dict[str, Any] = {}
        for name in self.__dataclass_fields__:
            val = getattr(self, name)
            if isinstance(val, np.ndarray) and val.ndim >= 1 and name not in ("t", "nozzle_body") and val.shape[0] == self.n:
                kw[name] = val[k:k + 1].copy()
            else:
                kw[name] = val
        return Trajectory(**kw)

    def system_com(self) -> FloatArray:
        """(N,T,3) centre of mass of the whole lander (main body + footpad masses), world m."""
        mb, mp = self.m_body, self.m_pad
        return np.asarray((mb * self.pos + mp * self.pad_pos.sum(axis=2)) / (mb + 4 * mp), dtype=np.float64)

    def system_com_at(self, k: int) -> FloatArray:
        """(N,3) `system_com` at output instant k alone (the same numbers), world m."""
        mb, mp = self.m_body, self.m_pad
        return np.asarray((mb * self.pos[:, k] + mp * self.pad_pos[:, k].sum(axis=1)) / (mb + 4 * mp), dtype=np.float64)


def phases_from(t: FloatArray, t_contact: FloatArray, cfg: LanderConfig, vel: FloatArray,
                omega: FloatArray) -> NDArray[np.uint8]:
    """Phase codes (N,T) from the contact time, the engine timeline and the rest criterion."""
    me = cfg.main_engine
    tc = t_contact[:, None]
    ph = np.zeros((t_contact.size, t.size), dtype=np.uint8)
    ph[t[None, :] >= tc] = PHASE_CONTACT
    ph[t[None, :] >= tc + me.shutdown_delay] = PHASE_SHUTDOWN_COMMANDED
    t_off = tc + me.shutdown_delay + me.tailoff_time
    ph[t[None, :] >= t_off] = PHASE_ENGINE_OFF
    ph[t[None, :] >= t_off + cfg.thrusters.window] = PHASE_THRUSTERS_DONE
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    need = max(1, int(round(cfg.sim.rest_time / dt)))
    # the first output slow (|v|, |omega| < rest_speed) for `need` outputs in a row after the
    # thruster window, compiled (criteria_kernels.first_rest; numpy's norms to the last bit)
    from mars_lander_sim.core.criteria_kernels import first_rest

    k_rest = first_rest(np.asarray(vel, dtype=np.float64), np.asarray(omega, dtype=np.float64), ph,
                        float(cfg.sim.rest_speed), need, PHASE_THRUSTERS_DONE)
    for n in np.flatnonzero(k_rest >= 0):
        ph[n, k_rest[n]:] = PHASE_AT_REST
    return ph

"""The second-order kick of the explicit gear (`sim.fine_scheme: sdirk2`; docs/performance.md,
"The fine kick, session 9").

The drift-kick-drift step (`verlet`) takes every force at the mid-step positions, but its kick is
first order: the explicit damping (primary bar, secondary struts, rod hinge) and the soil's
normal force and friction coefficient are taken at the start-of-step velocities, and the
footpad's soil damping by backward Euler. This kick, on the same drift-kick-drift step:

- takes every force at velocities extrapolated to the middle of the step from the last two
  steps, v + (dt / 2) (v - v_prev) / dt_prev (`extrapolate`; a second-order estimate of v(t + dt/2)
  for a smooth motion; none on the first step of a call to `advance` or after a step of another
  gear). Measured on the table4-1 drop, the footpads' extrapolation is what turns the step's
  crush error from first to second order (the body's and the rods' alone do not);
- advances each footpad's velocity by the two-stage, L-stable, stiffly accurate SDIRK rule
  (Alexander 1977; gamma = 1 - 1/sqrt(2)) in the soil's damping-friction resistance, the pad's
  other forces (bar, struts, weight, the soil's elastic force) held at their mid-step value
  (`sdirk2_pad`; without soil damping exactly the drift-kick-drift kick). The friction
  coefficient is frozen at the extrapolated mid-step velocity, or (`sim.impact_friction:
  implicit`) taken at each stage's own velocity by `forces.implicit_friction`'s Newton solve.

The body's gyroscopic term stays at the start-of-step rate (the work ledger's mean rate needs the
start value; the term is a small first-order remainder). Forces linear in time through the step
(extrapolated from the last step's, which makes a soil-slaved pad's end-of-step velocity that of
the end-of-step force) were measured and left out: no gain at 5e-5 / 1e-4 s, worse at 2e-4 s.
"""

from __future__ import annotations

import math
from typing import Any

import numpy.typing as npt
from numba import njit

from mars_lander_sim.core.model.forces import implicit_friction, solve3
from mars_lander_sim.core.model.patch import FASTMATH

Arr = npt.NDArray[Any]
Vec6 = tuple[float, float, float, float, float, float]

#: the SDIRK stage coefficient, 1 - 1/sqrt(2) (L-stable, second order; Alexander 1977)
GAMMA = 1.0 - 1.0 / math.sqrt(2.0)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def extrapolate(n: int, v: Arr, w: Arr, pv: Arr, fx: float, start: Arr, prev: Arr) -> None:
    """The velocities of sample n at the middle of the step, in place: each of the body velocity v
    (m/s), rate w (rad/s) and footpad velocities pv (m/s) becomes x + fx (x - x_prev),
    fx = (dt / 2) / dt_prev (0: no history, x unchanged). The start-of-step values are kept in
    start (18,) and become prev (18,) for the next step."""
    for k in range(3):
        start[k] = v[n, k]
        start[3 + k] = w[n, k]
    for i in range(4):
        for k in range(3):
            start[6 + 3 * i + k] = pv[n, i, k]
    for k in range(3):
        v[n, k] += fx * (start[k] - prev[k])
        w[n, k] += fx * (start[3 + k] - prev[3 + k])
    for i in range(4):
        for k in range(3):
            pv[n, i, k] += fx * (start[6 + 3 * i + k] - prev[6 + 3 * i + k])
    for k in range(18):
        prev[k] = start[k]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def sdirk2_pad(par: Arr, pts: Arr, n_load: int, newton: bool, mp: float, dt: float, C: Arr, J: Arr,
               u0: float, u1: float, u2: float, f0: float, f1: float, f2: float,
               s0: float, s1: float, s2: float) -> Vec6:
    """One footpad's velocity over a step by the two-stage SDIRK rule (Alexander, gamma =
    1 - 1/sqrt(2); L-stable, stiffly accurate, second order) in the soil's resistance D(v):
    mp dv/dt = f + s - D(v), f and s held at their mid-step values.

    u (m/s): the start-of-step velocity; f (N): the pad's explicit gear forces at the middle of
    the step (bar, struts, weight, extension); s (N): the soil's elastic force there; C (3 x 3,
    N s/m): D's matrix, D(v) = C v with the friction coefficient frozen; newton: D at each stage's
    own velocity instead (`forces.implicit_friction` on the loaded disc points pts, n_load of them;
    J its Jacobian work array). Stage 1: mp V1 + gamma dt D(V1) = mp u + gamma dt (f + s); stage 2:
    mp v' + gamma dt D(v') = mp u + dt (f + s - (1 - gamma) D(V1)). Without D: v' = u + dt (f + s)
    / mp, the drift-kick-drift kick.

    Returns v' (m/s) and the soil's mean force on the pad over the step (N), mp (v' - u) / dt - f:
    exactly what the momentum update applied, for the work ledger. (f and s are summed in this
    function, not by the caller: a sum shared with the euler kick's code would let the compiler's
    fast-math rewrite that kick's arithmetic and the default stepping would not stay bit-identical.)"""
    hg = GAMMA * dt
    b0 = mp * u0 + hg * f0 + hg * s0
    b1 = mp * u1 + hg * f1 + hg * s1
    b2 = mp * u2 + hg * f2 + hg * s2
    V0, V1, V2 = solve3(mp, hg, C, b0, b1, b2)
    if newton and n_load > 0:
        V0, V1, V2, D0, D1, D2 = implicit_friction(par, pts, n_load, mp, hg, b0, b1, b2, V0, V1, V2, J)
    else:
        D0 = C[0, 0] * V0 + C[0, 1] * V1 + C[0, 2] * V2
        D1 = C[1, 0] * V0 + C[1, 1] * V1 + C[1, 2] * V2
        D2 = C[2, 0] * V0 + C[2, 1] * V1 + C[2, 2] * V2
    e = 1.0 - GAMMA
    b0 = mp * u0 + dt * (f0 + s0 - e * D0)
    b1 = mp * u1 + dt * (f1 + s1 - e * D1)
    b2 = mp * u2 + dt * (f2 + s2 - e * D2)
    x0, x1, x2 = solve3(mp, hg, C, b0, b1, b2)
    if newton and n_load > 0:
        x0, x1, x2, _d0, _d1, _d2 = implicit_friction(par, pts, n_load, mp, hg, b0, b1, b2, x0, x1, x2, J)
    return x0, x1, x2, mp * (x0 - u0) / dt - f0, mp * (x1 - u1) / dt - f1, mp * (x2 - u2) / dt - f2

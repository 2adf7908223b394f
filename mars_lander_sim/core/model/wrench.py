"""The main body's pieces of the step that are not soil or gear laws (moved out of forces.py
unchanged in session 20, to keep that file under 600 lines; forces.py re-exports them): the
settled step's n x n Cholesky solve, a footpad's soil damping added to the body's 6 x 6 system,
and the attitude thrusters' wrench. numba inlines them into `kernel.advance`. All SI."""

# ruff: noqa: E702  (short component updates on one line, as in kernel.py and forces.py)
from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from mars_lander_sim.core.model.patch import FASTMATH

Arr = npt.NDArray[Any]
Sym6 = tuple[float, float, float, float, float, float]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def solve_spd(A: Arr, b: Arr) -> None:
    """Solve A x = b for a symmetric positive definite n x n A (Cholesky; A and b overwritten, x in b)."""
    n = b.shape[0]
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            x = A[i, j]
            for k in range(j):
                x -= A[i, k] * A[j, k]
            A[i, j] = x / d
    for i in range(n):
        x = b[i]
        for k in range(i):
            x -= A[i, k] * b[k]
        b[i] = x / A[i, i]
    for i in range(n - 1, -1, -1):
        x = b[i]
        for k in range(i + 1, n):
            x -= A[k, i] * b[k]
        b[i] = x / A[i, i]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def add_pad_damping(D6: Arr, R: Arr, C: Arr, Sc: Sym6, dt: float, r0: float, r1: float, r2: float) -> None:
    """Add to the body's 6 x 6 damping matrix D6 (body frame, (v_B, w_B), N s/m ...) one footpad's
    soil damping C + dt S (world, 3 x 3) as if the pad at the world offset r (m) from the CoM were
    rigidly fixed to the body: G^T R^T (C + dt S) R G with G = [I, -[rho]x], rho = R^T r."""
    X = np.empty((3, 3))
    Y = np.empty((3, 3))
    for k in range(3):  # C + dt S, world
        for c in range(3):
            Y[k, c] = C[k, c]
    Y[0, 0] += dt * Sc[0]; Y[0, 1] += dt * Sc[1]; Y[0, 2] += dt * Sc[2]
    Y[1, 0] += dt * Sc[1]; Y[1, 1] += dt * Sc[3]; Y[1, 2] += dt * Sc[4]
    Y[2, 0] += dt * Sc[2]; Y[2, 1] += dt * Sc[4]; Y[2, 2] += dt * Sc[5]
    for k in range(3):  # X = R^T Y R (body frame)
        for c in range(3):
            x = 0.0
            for a in range(3):
                for b in range(3):
                    x += R[a, k] * Y[a, b] * R[b, c]
            X[k, c] = x
    p0 = R[0, 0] * r0 + R[1, 0] * r1 + R[2, 0] * r2
    p1 = R[0, 1] * r0 + R[1, 1] * r1 + R[2, 1] * r2
    p2 = R[0, 2] * r0 + R[1, 2] * r1 + R[2, 2] * r2
    # G = [I, -P] with P = [rho]x; D += [[X, -X P], [-P^T X, P^T X P]] = [[X, -X P], [P X, -P X P]]
    P = np.empty((3, 3))
    P[0, 0] = 0.0; P[0, 1] = -p2; P[0, 2] = p1
    P[1, 0] = p2; P[1, 1] = 0.0; P[1, 2] = -p0
    P[2, 0] = -p1; P[2, 1] = p0; P[2, 2] = 0.0
    XP = np.empty((3, 3))
    for k in range(3):
        for c in range(3):
            XP[k, c] = X[k, 0] * P[0, c] + X[k, 1] * P[1, c] + X[k, 2] * P[2, c]
    for k in range(3):
        for c in range(3):
            D6[k, c] += X[k, c]
            D6[k, 3 + c] -= XP[k, c]
            D6[3 + c, k] -= XP[k, c]
            D6[3 + k, 3 + c] -= P[k, 0] * XP[0, c] + P[k, 1] * XP[1, c] + P[k, 2] * XP[2, c]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def thruster_wrench(R: Arr, thrust_n: Arr, thr_pos: Arr,
                    thr_dir: Arr) -> tuple[float, float, float, float, float, float]:
    """World force (N) and body-frame moment (N m) of the ten attitude thrusters."""
    Ft0 = 0.0; Ft1 = 0.0; Ft2 = 0.0; Mt0 = 0.0; Mt1 = 0.0; Mt2 = 0.0
    for k in range(10):
        f = thrust_n[k]
        if f <= 0.0:
            continue
        fx = f * thr_dir[k, 0]; fy = f * thr_dir[k, 1]; fz = f * thr_dir[k, 2]
        Ft0 += R[0, 0] * fx + R[0, 1] * fy + R[0, 2] * fz
        Ft1 += R[1, 0] * fx + R[1, 1] * fy + R[1, 2] * fz
        Ft2 += R[2, 0] * fx + R[2, 1] * fy + R[2, 2] * fz
        Mt0 += thr_pos[k, 1] * fz - thr_pos[k, 2] * fy
        Mt1 += thr_pos[k, 2] * fx - thr_pos[k, 0] * fz
        Mt2 += thr_pos[k, 0] * fy - thr_pos[k, 1] * fx
    return Ft0, Ft1, Ft2, Mt0, Mt1, Mt2

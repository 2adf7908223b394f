"""The record of one output interval of `kernel.advance` (moved out of kernel.py unchanged in
session 13; numba inlines it into the step): the state at the interval's end into the output
arrays, or, inside a settled step (n_sub 0), the last record repeated (`stepparts.repeat_record`)."""

# ruff: noqa: E702  (short component updates on one line, as in kernel.py and forces.py)
from __future__ import annotations

from typing import Any

import numpy.typing as npt
from numba import njit

from mars_lander_sim.core.model.forces import P_ROD_XMAX, _table
from mars_lander_sim.core.model.patch import FASTMATH
from mars_lander_sim.core.model.stepparts import repeat_record

Arr = npt.NDArray[Any]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def record_interval(k_o: int, n: int, n_sub: int, state: Any, acc_now: tuple[float, float, float], o_eng_now: float,
                    thr_applied: bool, thrust: Arr, t_contact: Arr, par: Arr, shift_tab: Arr, outs: Any) -> None:
    """Sample n's record k_o (skipped past the arrays' end) into outs (o_pos ... o_contact, as
    `kernel.advance`'s); state (r, v, w, q, al, dmax, p, Fcon): position r (m), attitude q, velocity v
    (m/s), rate w (rad/s), acceleration o_acc_now (m/s^2), crush dmax (m), rod angle al (rad) and its
    shift (m), footpads p (m) and their soil forces Fcon (N), engine thrust o_eng_now (N), the
    thrusters' thrust (N, 0 outside their window: thr_applied) and the first contact's time (s)."""
    r, v, w, q, al, dmax, p, Fcon = state; o_acc_now0, o_acc_now1, o_acc_now2 = acc_now
    (o_pos, o_quat, o_vel, o_omega, o_acc, o_stroke, o_alpha, o_shift, o_pad, o_padF, o_engine, o_thrust,
     o_contact) = outs
    if n_sub == 0 and k_o < o_pos.shape[1]:
        repeat_record(k_o, n, o_pos, o_quat, o_vel, o_omega, o_acc, o_stroke, o_alpha, o_shift, o_pad,
                       o_padF, o_engine, o_thrust, o_contact)
    elif k_o < o_pos.shape[1]:
        for k in range(3):
            o_pos[n, k_o, k] = r[n, k]; o_vel[n, k_o, k] = v[n, k]; o_omega[n, k_o, k] = w[n, k]
        o_acc[n, k_o, 0] = o_acc_now0; o_acc[n, k_o, 1] = o_acc_now1; o_acc[n, k_o, 2] = o_acc_now2
        for k in range(4):
            o_quat[n, k_o, k] = q[n, k]
        for i in range(4):
            o_stroke[n, k_o, i, 0] = dmax[n, i, 0]; o_stroke[n, k_o, i, 1] = dmax[n, i, 1]
            o_alpha[n, k_o, i] = al[n, i]
            o_shift[n, k_o, i] = _table(shift_tab, par[P_ROD_XMAX], al[n, i])
            for k in range(3):
                o_pad[n, k_o, i, k] = p[n, i, k]; o_padF[n, k_o, i, k] = Fcon[i, k]
        o_engine[n, k_o] = o_eng_now
        for k in range(10):
            o_thrust[n, k_o, k] = thrust[n, k] if thr_applied else 0.0
        o_contact[n, k_o] = t_contact[n]

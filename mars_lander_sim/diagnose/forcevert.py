"""The force scan's vertical axis: a matched filter for a missing VERTICAL force on the main body (issue 16, session 16).

The force scan (forcescan.py) tests a box of horizontal force (world x, y); a propellant slam on the
tank top, a late thrust blip or a vertical cable snatch is a box of force along world z, which no
horizontal template can stand for (session 15's blind check: a 800-2000 N vertical half-sine 100-300 ms
after touchdown was named ``propellant_slosh``). This module is the same matched filter on axis z:

* the template is the model's own response to a vertical force, simulated like the horizontal
  elements (one batch of ``E_z`` elementary boxes, 10 ms apart, from 10 ms before the simulated
  touchdown to ``SPAN_Z_S`` after it, ``ELEM_N`` newtons each). An element is a trapezoid of
  ``VerticalBoxes`` (boxterm.BodyForceBoxTerm's form: F_W = (0, 0, ELEM_N) w(t - t_0; T), w with EDGE_S = 5 ms linear edges,
  t_0 = s_e - EDGE_S / 2, T = ELEM_S + EDGE_S, s_e the element's start): consecutive trapezoids sum to
  a box of 5 ms edges, the same impulse ELEM_N ELEM_S as the horizontal element, and the term has a
  compiled law (fastlaws "body_box"), so the batch runs at the fast path's speed. The force acts
  through the same contact and gear dynamics as any body force (Newton-Euler, the paper's Eq. 7-8).
* a box of F_z on [t_a, t_b) leaves r = F_z sum_{e in [a, b)} h_{e,z} + noise to first order; its
  least-squares F_z and variance come from forcescan.element_stats / box_estimates with one
  direction (k = 1, boxsums.py), and q(a, L) = F_z^2 / (s_z^2(a, L) + A^-1) is chi^2 with 1 degree of freedom
  under the clean floor s_z^2 (N^2), **calibrated separately** on clean recordings
  (scripts/calibrate_forcescan.py stats --vertical-only, fit-z). Measured, its floor is not larger
  at contact than the horizontal one (29 N at touchdown rising to ~95 N at 400 ms for 20 ms boxes,
  against a flat 66-80 N; docs/diagnose.md, "Vertical body forces, session 16").
* the branch detects when max Z over its boxes exceeds ``threshold_z`` (config/diagnose_force_null.yaml);
  its box is located like the horizontal one (forcescan.locate_box).

Where it goes (forcescan.detect): the horizontal scan is unchanged and takes precedence; when it does
not detect and this branch does, the verdict's force scan becomes the vertical one (``branch``
"vertical", its box, the accelerometer f_z flagged when no other detector has a corroborated mismatch
on the accelerometer), and its box is a rival of any named term (acceptance.box_rival: a free F_z over
the box, linear in F_z), whoever found the mismatch: a term is named only when it explains the
recording clearly better than a late vertical body force does.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.diagnose.boxterm import EDGE_S, BodyForceBoxTerm
from mars_lander_sim.diagnose.boxsums import (ELEM_N, ELEM_S, best_box, box_estimates, box_fit, element_responses,
                                              element_stats, locate_box)

FloatArray = NDArray[np.float64]

class VerticalBoxes(BodyForceBoxTerm):
    """The vertical elements (module doc; not a candidate): boxterm.BodyForceBoxTerm's form and
    parameter layout, F_W = (F_x, F_y, F_z) w(t - t_0; T) N (world), M_B = (M_x, M_y, M_z) w N m (body),
    w = clip(min(tau, T - tau) / EDGE_S, 0, 1), tau = t - t_0 (sim clock, s); its compiled law is the
    same ("body_box", fastlaws.py; set again: a subclass takes the generic path otherwise)."""

    name = "vertical_boxes"
    fast_law = "body_box"


#: Elementary vertical boxes start from 10 ms before the simulated touchdown to SPAN_Z_S after it, s
#: (longer than the horizontal SPAN_S: a late slam from 400 ms lasts up to 120 ms).
SPAN_Z_S = 0.50


def template_rows_z(t_touch_sim: float) -> FloatArray:
    """Parameter rows (E_z, 8) of ``VerticalBoxes`` for the vertical elements (module doc):
    F = (0, 0, ELEM_N) N, M = 0, t_0 = s_e - EDGE_S / 2 (sim clock, s), T = ELEM_S + EDGE_S (s)."""
    starts = t_touch_sim + np.arange(-ELEM_S, SPAN_Z_S - 1e-9, ELEM_S)
    rows = np.zeros((starts.size, 8))
    rows[:, 2] = ELEM_N
    rows[:, 6] = starts - 0.5 * EDGE_S
    rows[:, 7] = ELEM_S + EDGE_S
    return rows


def element_starts(rows: FloatArray) -> FloatArray:
    """The elements' starts s_e (sim clock, s) of ``template_rows_z`` rows."""
    return rows[:, 6] + 0.5 * EDGE_S


def templates_z(d: Any) -> tuple[list[dict[str, FloatArray]], list[FloatArray], FloatArray]:
    """The vertical elements of a Diagnoser ``d`` after its model uncertainty, simulated in one batch:
    (H_z: E_z residual changes per newton, channel -> (T, n); their normalised residual vectors z_k
    (zvector order, for the rival); element starts, recording clock, s)."""
    rows = template_rows_z(float(d.nominal_run_.t_touch[0]))
    H, zk = element_responses(d, VerticalBoxes, rows)
    return H, zk, element_starts(rows) + d.alignment_.offset


def scan_z(series: list[Any], Hz: list[dict[str, FloatArray]], times: dict[str, FloatArray],
           signal_names: dict[str, tuple[str, ...]], t_elem_rec: FloatArray, null: Any) -> dict[str, Any]:
    """The vertical scan against the calibrated floor ``null.s2_z`` and ``null.threshold_z``:
    {"z", "threshold", "box_s" (recording clock), "force_z_n" (N, world z), "detected"}."""
    b, G = element_stats(series, Hz, times, signal_names, axes=1)
    F, V = box_estimates(b, G, null.min_len, null.max_len)
    s2 = null.table(vertical=True)
    E = min(s2.shape[0], F.shape[0])
    thr = float(null.threshold_z or np.inf)
    _, _, z = best_box(F[:E], V[:E], s2[:E])
    a, L = locate_box(F[:E], V[:E], s2[:E], thr)
    t0 = float(t_elem_rec[a])
    return {"z": z, "threshold": null.threshold_z, "box_s": [t0, t0 + L * ELEM_S], "force_z_n": float(F[a, L, 0]),
            "detected": bool(z > thr)}


def run(d: Any, series: list[Any], times: dict[str, FloatArray], names: dict[str, tuple[str, ...]],
        null: Any) -> dict[str, Any] | None:
    """The vertical branch of forcescan.detect on a Diagnoser ``d`` (series, times, names: the scan's
    inputs, forcescan.templates), or None when the floor has no vertical branch. Keeps the elements'
    normalised residual vectors in ``d.force_templates_zv_`` = (z_k, element starts, ELEM_N) for the
    rival (``box_rival``)."""
    d.force_templates_zv_ = None
    if null.threshold_z is None or not null.s2_z:
        return None
    Hz, zk, t_el = templates_z(d)
    d.force_templates_zv_ = (zk, t_el, ELEM_N)
    return scan_z(series, Hz, times, names, t_el, null)


def box_rival(d: Any) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """The vertical scan's answer as a rival (acceptance.box_rival): a free F_z (N) over the box it
    detected, linear in F_z (the elementary responses summed over the box): (F (1,), z at the
    least-squares F, J (n, 1)); None unless the vertical branch is the scan's detection."""
    fs_ = getattr(d, "force_scan_", None) or {}
    tz = getattr(d, "force_templates_zv_", None)
    if fs_.get("branch") != "vertical" or not fs_.get("detected") or tz is None:
        return None
    zk, t_elem, elem_n = tz
    return box_fit(zk, t_elem, elem_n, fs_["box_s"], d._z_nominal, axes=1)

"""The force scans' box sums (issue 16): a box of force made of elementary responses, fitted by
cumulative sums against the detector's covariance Sigma = D + U U^T (forcescan.py's module doc: the
horizontal scan, k = 2 directions; forcevert.py: the vertical one, k = 1).

Kept apart from forcescan.py so that the vertical branch (forcevert.py) and the scan (forcescan.py)
share them without importing each other (the import contract forbids cycles).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.diagnose.detect import SignalSeries, _z_equivalent

FloatArray = NDArray[np.float64]

#: Elementary box length and spacing, s; its force, N (small against the contact forces, large
#: against the simulation's round-off).
ELEM_S = 0.01
ELEM_N = 400.0


@dataclass
class Stacked:
    """The residual and its covariance Sigma = diag(var) + U U^T stacked over signals (series order)."""

    r: FloatArray
    var: FloatArray
    U: FloatArray
    labels: list[tuple[str, str]]
    t: FloatArray

    @classmethod
    def of(cls, series: list[SignalSeries]) -> Stacked:
        r = np.concatenate([np.nan_to_num(s.r) for s in series])
        var = np.concatenate([np.where(np.isfinite(s.r), s.var, 1e30) for s in series])
        U = np.vstack([np.nan_to_num(s.U) for s in series])
        labels = [(s.channel, s.signal) for s in series for _ in range(len(s.t))]
        return cls(r, var, U, labels, np.concatenate([s.t for s in series]))

    def solve(self, X: FloatArray) -> FloatArray:
        """Sigma^-1 X (Woodbury): D^-1 X - D^-1 U (I + U^T D^-1 U)^-1 U^T D^-1 X."""
        Dx = X / (self.var if X.ndim == 1 else self.var[:, None])
        Ud = self.U / self.var[:, None]
        M = np.eye(self.U.shape[1]) + self.U.T @ Ud
        return Dx - Ud @ np.linalg.solve(M, self.U.T @ Dx)


def stack_like(series: list[SignalSeries], per_channel: dict[str, FloatArray], times: dict[str, FloatArray],
               signal_names: dict[str, tuple[str, ...]]) -> FloatArray:
    """A channel -> (T, n) array on the recording's samples, stacked in ``series`` order."""
    parts = []
    for s in series:
        j = signal_names[s.channel].index(s.signal)
        w = np.isin(times[s.channel], s.t)
        parts.append(np.nan_to_num(per_channel[s.channel][w, j]))
    return np.concatenate(parts)


def element_stats(series: list[SignalSeries], H: list[dict[str, FloatArray]], times: dict[str, FloatArray],
                  signal_names: dict[str, tuple[str, ...]], channels: tuple[str, ...] | None = None,
                  axes: int = 2) -> tuple[FloatArray, FloatArray]:
    """(b (E, k), G (E, k, E, k)): h_e^T Sigma^-1 r and h_e^T Sigma^-1 h_e' per element and
    direction, over the signals of ``channels`` (default all). ``H``: k E residual changes per
    newton (channel -> (T, n); E along the first direction, then E along the next, ...; k = ``axes``:
    2 = world x, y, the horizontal scan; 1 = world z, the vertical one, forcevert.py)."""
    ser = [s for s in series if channels is None or s.channel in channels]
    st = Stacked.of(ser)
    E = len(H) // axes
    Hs = np.column_stack([stack_like(ser, h, times, signal_names) for h in H])          # (n, kE)
    Hs = Hs.reshape(len(st.r), axes, E).transpose(0, 2, 1).reshape(len(st.r), axes * E)  # (n, [e, dir])
    SiH = st.solve(Hs)
    return (SiH.T @ st.r).reshape(E, axes), (Hs.T @ SiH).reshape(E, axes, E, axes)


def box_estimates(b: FloatArray, G: FloatArray, min_len: int, max_len: int) -> tuple[FloatArray, FloatArray]:
    """Per box [a, a + L) of elements: the least-squares force F (E, max_len + 1, k), N, and its
    covariance under Sigma, A^-1 (E, max_len + 1, k, k), N^2; NaN where no such box fits
    (k = b.shape[1] directions: 2 horizontal, 1 vertical)."""
    E, k = b.shape
    cb = np.vstack([np.zeros((1, k)), np.cumsum(b, axis=0)])
    Gf = G.reshape(E, k, E, k).transpose(1, 3, 0, 2)                       # (k, k, E, E)
    C = np.zeros((k, k, E + 1, E + 1))
    C[:, :, 1:, 1:] = np.cumsum(np.cumsum(Gf, axis=2), axis=3)
    F = np.full((E, max_len + 1, k), np.nan)
    V = np.full((E, max_len + 1, k, k), np.nan)
    for L in range(min_len, min(max_len, E) + 1):
        a = np.arange(0, E - L + 1)
        e = a + L
        A = (C[:, :, e, e] - C[:, :, a, e] - C[:, :, e, a] + C[:, :, a, a]).transpose(2, 0, 1)  # (S, k, k)
        A = A + 1e-12 * np.abs(A).max() * np.eye(k)
        Ai = np.linalg.inv(A)
        F[a, L] = np.einsum("sij,sj->si", Ai, cb[e] - cb[a])
        V[a, L] = Ai
    return F, V


def floor_variance(estimates: list[tuple[FloatArray, FloatArray]], smooth: int = 5) -> FloatArray:
    """The clean model floor per box, s^2(a, L) (N^2 per axis), from clean recordings' box
    estimates: mean |F|^2 / k less the statistical part tr(A^-1) / k (k directions: 2 horizontal,
    1 vertical), floored at 0, averaged over starts within +-``smooth`` elements (the floor's bursts
    come at no fixed instant)."""
    import warnings

    F = np.stack([f for f, _ in estimates])
    V = np.stack([v for _, v in estimates])
    with warnings.catch_warnings():  # boxes that run past the last element are NaN in every recording
        warnings.simplefilter("ignore", RuntimeWarning)
        k = float(F.shape[-1])
        raw = np.nanmean((F ** 2).sum(-1) / k - np.trace(V, axis1=-2, axis2=-1) / k, axis=0)
        raw = np.where(np.isfinite(raw), np.maximum(raw, 0.0), np.nan)
        out = np.full_like(raw, np.nan)
        for i in range(raw.shape[0]):
            out[i] = np.nanmean(raw[max(0, i - smooth): i + smooth + 1], axis=0)
    return out


def box_q(F: FloatArray, V: FloatArray, s2: FloatArray) -> FloatArray:
    """q(a, L) = F^T (s^2 I + A^-1)^-1 F: chi^2 with k degrees of freedom under the clean floor
    (k = F.shape[-1] directions)."""
    k = F.shape[-1]
    C = V + s2[..., None, None] * np.eye(k)
    C = np.where(np.isfinite(C), C, np.eye(k) * 1e30)
    Fz = np.nan_to_num(F)
    return np.einsum("...i,...i->...", Fz, np.linalg.solve(C, Fz[..., None])[..., 0])


def best_box(F: FloatArray, V: FloatArray, s2: FloatArray) -> tuple[int, int, float]:
    """(start element, length, normal-equivalent Z) of the box of largest q (``box_q``)."""
    q = box_q(F, V, s2)
    a, L = np.unravel_index(int(np.argmax(q)), q.shape)
    return int(a), int(L), float(_z_equivalent(np.array([q[a, L]]), F.shape[-1])[0])


def locate_box(F: FloatArray, V: FloatArray, s2: FloatArray, threshold: float) -> tuple[int, int]:
    """The detected box's location: among the boxes significant against the clean floor (their
    normal-equivalent Z above ``threshold``), the one of largest *statistical* q (against Sigma
    alone); without any, the floor's best. Detection uses the floor, location the noise: the
    floor falls faster with the box length than a white residual's (s^2 ~ L^-1.8 in the shipped
    table: the floor is short bursts) and is smallest late in the record, so the floor-weighted
    maximum prefers boxes longer than the effect or late ones its response lingers in (measured
    by injection: a 100 ms box at 30 ms found as [10, 140] ms, or as a 20 ms box at 380 ms).
    Returns (start element, length)."""
    q_floor = box_q(F, V, s2)
    z = _z_equivalent(q_floor.ravel(), F.shape[-1]).reshape(q_floor.shape)
    sig = (z > threshold) & np.isfinite(F[..., 0])
    if not sig.any():
        a, L = np.unravel_index(int(np.argmax(q_floor)), q_floor.shape)
        return int(a), int(L)
    q0 = np.where(sig, box_q(F, V, np.zeros(F.shape[:2])), -np.inf)
    a, L = np.unravel_index(int(np.argmax(q0)), q0.shape)
    return int(a), int(L)


def element_responses(d: Any, cls: Any, rows: FloatArray) -> tuple[list[dict[str, FloatArray]], list[FloatArray]]:
    """The elementary boxes of term class ``cls`` at parameter rows ``rows`` for a Diagnoser ``d``,
    simulated in one batch (the force scan's horizontal elements, forcescan.py, and its vertical ones,
    forcevert.py): per element the residual change per newton, channel -> (r_nominal - r_element) /
    ELEM_N (T, n), and the element run's normalised residual vector (zvector order)."""
    from mars_lander_sim.diagnose import align as al

    rec = d.recording_
    run = d._run([(cls, rows)], len(rows))
    r0 = d.residuals_before_
    H, zk = [], []
    for k in range(len(rows)):
        pk = d._pred(run, k)
        rk = al.residuals(rec, pk, d.alignment_.offset, d.alignment_.t_touch_rec)
        H.append({n: (r0[n] - rk[n]) / ELEM_N for n in r0})
        zk.append(d._zvec(pk))
    return H, zk


def box_fit(zk: list[FloatArray], t_elem: FloatArray, elem_n: float, box_s: list[float], z0: FloatArray,
            axes: int) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """A free force over a detected box, linear in its ``axes`` components, from the elementary runs'
    normalised residual vectors ``zk`` (axis-major: the E elements of axis 0, then of axis 1, ...;
    ``t_elem`` their E starts, recording clock, s; ``elem_n`` their force, N) summed over the elements
    inside ``box_s``: (F (axes,) N, z0 + J F, J (n, axes)) at the least-squares F against the nominal
    ``z0``; None when no element lies in the box. The force scan's own answer as a rival
    (acceptance.box_rival, forcevert.box_rival)."""
    E = len(t_elem)
    inside = [e for e in range(E) if box_s[0] - 1e-9 <= t_elem[e] < box_s[1] - 1e-9]
    if not inside:
        return None
    J = np.column_stack([sum(zk[ax * E + e] - z0 for e in inside) / elem_n for ax in range(axes)])
    F = -np.linalg.lstsq(J, z0, rcond=None)[0]
    return F, z0 + J @ F, J

"""The local stage of the fit: scipy.optimize.least_squares from several starts, batched.

Every start of every candidate is one ``least_squares`` problem (trust-region reflective,
bounds = the term's ``Param`` bounds, ``x_scale`` = its scales) on the normalised residual
z(theta) of a re-simulation. The problems run side by side in threads that only ever wait on a
broker: whenever every live problem is waiting for a residual, all requested parameter rows are
simulated as one batch (the terms are vectorised over samples), so k problems cost one
simulation per iteration, not k. Each residual request also simulates the forward-difference
rows (step ``0.01 x scale``, away from the upper bound), so the Jacobian that
``least_squares`` asks for at an accepted point is already there.

Uncertainty: the residuals are correlated in time (the model's own errors are smooth), so the
plain s^2 (J^T J)^-1 is too small. Here the covariance is the block-robust (cluster sandwich)
form, equivalent in the limit to a block bootstrap of the residuals:
    C = (J^T J)^-1 [sum_b (J_b^T z_b)(J_b^T z_b)^T] (J^T J)^-1 * B / (B - k),
the blocks b being ``BLOCK_S`` of time (every signal in that time span together), B of them,
plus the propagated model uncertainty of the estimated conditions (:func:`robust_cov`).
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

FloatArray = NDArray[np.float64]

#: Length of the time blocks of the robust covariance, s (the model error's correlation time:
#: the crush lasts ~0.1 s; the ensemble's deviations change sign on ~20-50 ms).
BLOCK_S = 0.05

#: A start stops once its best chi^2 has gained less than STOP_GAIN x sqrt(2 n) over its last two
#: residual evaluations (n residuals; sqrt(2 n) is the spread of a chi^2 of n, so a smaller gain
#: cannot change a comparison between models): its best point so far is the fit. Measured on
#: rec_001 of generate(9, 1): the rival forms (8 evaluations allowed) had stopped improving after
#: 3, and the leading candidate still gained 1468 and 432 (sqrt(2 n) = 168) in its last two.
STOP_GAIN = 1.0


@dataclass
class Problem:
    """One start of one candidate: name, start, bounds, finite-difference steps; results after run."""

    name: str
    x0: FloatArray
    lo: FloatArray
    hi: FloatArray
    h: FloatArray
    x: FloatArray | None = None
    chi2: float = np.inf
    J: FloatArray | None = None
    z: FloatArray | None = None
    nfev: int = 0
    cache: dict[tuple[float, ...], tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    best: list[float] = field(default_factory=list)  # best chi^2 after each new evaluation
    stopped: bool = False  # stopped by the gain rule (STOP_GAIN), not by least_squares


class _Converged(Exception):
    """Raised inside least_squares' residual call when a start's gain fell below the noise."""


class _Broker:
    """Collects residual requests of the worker threads and evaluates them as one batch."""

    def __init__(self, n_workers: int) -> None:
        self.cond = threading.Condition()
        self.pending: list[tuple[list[tuple[str, FloatArray]], list[Any]]] = []
        self.active = n_workers
        self.error: BaseException | None = None

    def request(self, rows: list[tuple[str, FloatArray]]) -> list[FloatArray]:
        slot: list[Any] = []
        with self.cond:
            self.pending.append((rows, slot))
            self.cond.notify_all()
            while not slot:
                self.cond.wait()
        if isinstance(slot[0], BaseException):
            raise slot[0]
        return slot[0]

    def done(self) -> None:
        with self.cond:
            self.active -= 1
            self.cond.notify_all()

    def serve(self, evaluate: Callable[[list[tuple[str, FloatArray]]], list[FloatArray]]) -> None:
        while True:
            with self.cond:
                self.cond.wait_for(lambda: self.active == 0 or len(self.pending) >= self.active)
                if self.active == 0 and not self.pending:
                    return
                batch, self.pending = self.pending, []
            rows = [r for reqs, _ in batch for r in reqs]
            try:
                zs: list[Any] = evaluate(rows)
                out, i = [], 0
                for reqs, _ in batch:
                    out.append(zs[i:i + len(reqs)])
                    i += len(reqs)
            except BaseException as err:  # delivered to every waiting worker
                out = [err] * len(batch)  # type: ignore[list-item]  # each waiting worker re-raises it
            with self.cond:
                for (_, slot), res in zip(batch, out):
                    slot.append(res)
                self.cond.notify_all()


def _fd_rows(p: Problem, x: FloatArray) -> tuple[list[FloatArray], FloatArray]:
    steps = np.where(x + p.h <= p.hi, p.h, -p.h)
    rows = [x.copy()]
    for j in range(len(x)):
        xj = x.copy()
        xj[j] += steps[j]
        rows.append(xj)
    return rows, steps


def run_problems(problems: list[Problem], evaluate: Callable[[list[tuple[str, FloatArray]]], list[FloatArray]],
                 scales: dict[str, FloatArray], max_nfev: int = 8, stop_gain: float | None = STOP_GAIN) -> list[Problem]:
    """Solve every problem with least_squares, batching their simulations; returns them solved.

    ``stop_gain`` (None: off): a problem stops when its best chi^2 improved by less than
    stop_gain x sqrt(2 n) over its last two evaluations (``STOP_GAIN``); its result is then its
    best evaluated point (the one least_squares would keep: it accepts only improving steps)."""
    broker = _Broker(len(problems))

    def residual_and_jac(p: Problem, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        key = tuple(np.round(x, 12))
        if key not in p.cache:
            rows, steps = _fd_rows(p, x)
            zs = broker.request([(p.name, r) for r in rows])
            J = np.column_stack([(zs[1 + j] - zs[0]) / steps[j] for j in range(len(x))])
            p.cache[key] = (zs[0], J)
            p.nfev += 1
            c = float(zs[0] @ zs[0])
            p.best.append(min(c, p.best[-1]) if p.best else c)
        return p.cache[key]

    def fun(p: Problem, x: FloatArray) -> FloatArray:
        z = residual_and_jac(p, x)[0]
        if stop_gain is not None and len(p.best) >= 3 and p.best[-3] - p.best[-1] < stop_gain * np.sqrt(2.0 * z.size):
            p.stopped = True
            raise _Converged
        return z

    def work(p: Problem) -> None:
        try:
            x0 = np.clip(p.x0, p.lo, p.hi)
            x0 = np.where(x0 >= p.hi, p.hi - 1e-9 * (p.hi - p.lo), np.where(x0 <= p.lo, p.lo + 1e-9 * (p.hi - p.lo), x0))
            try:
                sol = least_squares(lambda x: fun(p, x), x0, jac=lambda x: residual_and_jac(p, x)[1],
                                    bounds=(p.lo, p.hi), method="trf", x_scale=scales[p.name], max_nfev=max_nfev)
                x_end = sol.x
            except _Converged:  # the gain rule: the best point evaluated so far
                key = min(p.cache, key=lambda k: float(p.cache[k][0] @ p.cache[k][0]))
                x_end = np.array(key, dtype=float)
            z, J = residual_and_jac(p, x_end)
            p.x, p.z, p.J, p.chi2 = np.asarray(x_end, dtype=float).copy(), z, J, float(z @ z)
        except BaseException:  # the broker's error, or the solver's: keep the start as it was
            p.x = None
        finally:
            broker.done()

    threads = [threading.Thread(target=work, args=(p,), daemon=True) for p in problems]
    for t in threads:
        t.start()
    broker.serve(evaluate)
    for t in threads:
        t.join()
    return problems


def robust_cov(J: FloatArray, z: FloatArray, blocks: FloatArray, U: FloatArray | None = None,
               groups: FloatArray | None = None, J_raw: FloatArray | None = None) -> FloatArray:
    """Covariance (k, k) of the parameters at an optimum, in their units squared.

    The block-robust (cluster sandwich) part of the module docstring, plus, given the model's own
    uncertainty as a basis U (n, m) of the normalised residual (the +-1 sigma responses of the
    estimated touchdown conditions, the ensemble's deviations, the step correction and the clock
    error: uncertainty.uncertainty_basis, so that U U^T is their covariance), its propagation
    A^-1 (J^T U)(J^T U)^T A^-1 with A = J^T J. The conditions are estimated once and held fixed
    during the fit, so their error is the same in every time block: at the optimum the block
    scores sum to zero and the sandwich cannot see it; a linearised least-squares estimate moves
    by -A^-1 J^T dz for a residual change dz, hence the second term. Given signal ``groups``, the
    third term is their delete-one-group jackknife (:func:`group_jackknife_cov`): the form error;
    ``J_raw``: the unwhitened Jacobian where J is whitened (decide.joint_refine). NaN when A is singular.
    """
    k = J.shape[1]
    A = J.T @ J
    try:
        Ainv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return np.full((k, k), np.nan)
    ids = np.unique(blocks)
    S = np.zeros((k, k))
    for b in ids:
        sel = blocks == b
        g = J[sel].T @ z[sel]
        S += np.outer(g, g)
    B = len(ids)
    C = Ainv @ S @ Ainv * (B / max(B - k, 1))
    if U is not None and U.size:
        G = Ainv @ (J.T @ U)
        C = C + G @ G.T
    if groups is not None:  # the spread between signal groups: the candidate's form (below)
        Cj = group_jackknife_cov(J, z, groups, J_raw=J_raw)
        if Cj is not None:
            C = C + Cj
    return np.asarray(C, dtype=np.float64)


#: A group outside which a term does not act at all (its unwhitened Jacobian holds less than this
#: share of the information of some parameter outside the group: a sensor term on one channel) is
#: not deleted by the jackknife of a whitened fit: what is left there is the whitening's leakage
#: into the other channels, and that delete-one step is noise, not form spread. Measured (session
#: 16, fresh seed 44 rec_008, an accelerometer drift polished in the joint form): without the
#: accelerometer 5.7e-4 of the whitened information was left, and that one step put the drift's std
#: at 19.5 m/s^3 against 0.16 from the sandwich. Judged on the whitened Jacobian instead, the rule
#: also skipped a leg friction's own strokes (0.65-0.70 % of its information is in the body's
#: motion, fresh seed 45 rec_006), which left the friction's covariance a line (correlation -1.000)
#: and its force at the crush speed at +-0.5 N against a 28 N error: real, if small, information.
NO_ACTION_SHARE = 1e-9


def group_jackknife_cov(J: FloatArray, z: FloatArray, groups: FloatArray, max_cond: float = 1e8,
                        J_raw: FloatArray | None = None) -> FloatArray | None:
    """Delete-one-group jackknife covariance (k, k) of the parameters at an optimum, or None.

    Groups are sets of signals (a channel, or one leg's strokes). Without group g the optimum
    moves by one Gauss-Newton step d_g = -(A - J_g^T J_g)^-1 J_-g^T z_-g; C = (G - 1) / G sum_g (d_g - mean d)(d_g - mean d)^T over the
    G groups whose removal leaves the parameters determined (condition number below max_cond) and,
    given the unwhitened ``J_raw`` of a whitened J, where the term acts outside the group at all
    (``NO_ACTION_SHARE``).
    If the candidate's form is right, the groups agree to within their noise; a form that
    differs from the truth (Coulomb + viscous against Stribeck, an extension against a config
    change) is fitted differently by the pose, the accelerometer and each leg's strokes, and
    that spread is what the block sandwich, which sees one joint optimum, cannot show."""
    A = J.T @ J
    grad = J.T @ z
    ds = []
    for g in np.unique(groups):
        sel = groups == g
        Jg = J[sel]
        Am = A - Jg.T @ Jg
        sc = np.sqrt(np.maximum(np.diag(A), 1e-300))  # the condition of the unit-free matrix
        if not np.all(np.isfinite(Am)) or np.linalg.cond(Am / np.outer(sc, sc)) > max_cond:
            continue
        if J_raw is not None:  # the term acts on this group only: the rest is the whitening's leakage
            Jr = J_raw[sel]
            Ar = J_raw.T @ J_raw
            if np.min(np.diag(Ar - Jr.T @ Jr) / np.maximum(np.diag(Ar), 1e-300)) < NO_ACTION_SHARE:
                continue
        ds.append(-np.linalg.solve(Am, grad - Jg.T @ z[sel]))
    if len(ds) < 2:
        return None
    D = np.array(ds)
    D = D - D.mean(axis=0)
    G = len(ds)
    return np.asarray((G - 1) / G * D.T @ D, dtype=np.float64)


def robust_std(J: FloatArray, z: FloatArray, blocks: FloatArray, U: FloatArray | None = None) -> FloatArray:
    """Standard deviations of the parameters at an optimum: sqrt(diag(robust_cov)), their units."""
    return np.sqrt(np.maximum(np.diag(robust_cov(J, z, blocks, U)), 0.0))

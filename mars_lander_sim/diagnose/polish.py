"""The last stage of the fit: Gauss-Newton with wide central differences for the leading terms.

The re-simulated residual z(theta) is not smooth on small scales: a footpad's micro-slip burst
and the contact's step-size chatter change chi^2 by a few % for parameter changes of 1 % of a
scale. The local stage (localfit.py: least_squares with forward differences of 0.01 scale)
then follows gradients of that chatter. Measured on the seed 4 CoM recording (rec_003, truth
d = (-18.6, -18.8) mm): the local stage stopped at (-15.5, -12.1) mm with chi^2 33267; twelve
more least_squares evaluations wandered between 30048 and 30980; at the truth chi^2 is 18950.

Here each iteration simulates, in one batch, the point and its 2k central-difference
neighbours theta +- h_j e_j with a wide step h_j = ``H_WIDE`` x scale (so the Jacobian is the
response's slope over the chatter, not inside it), takes the Gauss-Newton step
delta = -(J^T J + lambda D)^-1 J^T z bounded to ``MAX_STEP`` scales per parameter and within
the bounds, and keeps the best point seen (a step that raises chi^2 is not taken; the step is
halved and the next iteration starts from the best point). Shape parameters (``Param.grid``,
e.g. a slosh frequency, whose residual oscillates in them) get a 10x narrower step.

With ``POLISH_STOP_GAIN`` set (off by default: measured and rejected, session 9), a candidate
stops once its best chi^2 has gained less than POLISH_STOP_GAIN x sqrt(2 n) over its last two
iterations (the local stage's rule, localfit.STOP_GAIN); its result is its best point so far
and the Jacobian of its last stencil. Measured on `generate(9, 1)`: every polish of rec_001 and
rec_002 gained less than sqrt(2 n) = 168 per iteration (strut_friction 9 then 0, the three rival
forms 0, the slosh 8 then 0, mass_error 23, 3, 11), but the rule changed rec_008's verdict JSON:
the config-form polish of pad_friction lost its final step's gain of 80 (chi^2 2721.9 -> 2801.9),
so two more candidates came within ALTERNATIVE_RATIO (the alternatives) and the acceptance's
``ok`` flipped; and the last stencil's Jacobian moved reported uncertainties (rec_002 zeta
+-0.0095 -> +-0.0013). A gain below the noise still moves threshold rules with candidates near
their boundary (docs/diagnose.md, "Session 9: diagnosis speed").
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np


#: Central-difference half-width, in parameter scales (the chatter's scale is ~0.01 scale).
H_WIDE = 0.15
#: Largest step per iteration, in parameter scales.
MAX_STEP = 1.5
#: Iterations (each one batch of 2k + 2 rows).
ITERATIONS = 4
#: The gain rule's factor (module docstring; None, the default: off, every iteration is run;
#: localfit.STOP_GAIN = 1.0 is the measured, rejected setting).
POLISH_STOP_GAIN: float | None = None


class _Polish:
    """One candidate's polish as a state machine: ``rows()`` to simulate, ``update(zs)`` with them."""

    def __init__(self, name: str, cls: Any, x0: np.ndarray, iterations: int) -> None:
        self.name, self.iterations, self.it = name, iterations, 0
        self.lo = np.array([p.lo for p in cls.params], dtype=float)
        self.hi = np.array([p.hi for p in cls.params], dtype=float)
        sc = np.array([p.scale for p in cls.params], dtype=float)
        shape = np.array([int(getattr(p, "grid", 0) or 0) > 0 for p in cls.params])
        self.h = np.where(shape, 0.1 * H_WIDE, H_WIDE) * sc
        self.radius = MAX_STEP * sc
        self.x = np.clip(np.asarray(x0, dtype=float), self.lo, self.hi)
        self.best_x, self.best_z, self.best_c = self.x, np.zeros(0), np.inf
        self.J = np.zeros((0, len(sc)))
        self._rows: list[np.ndarray] = []
        self.history: list[float] = []  # best chi^2 after each iteration
        self.stopped = False  # by the gain rule (STOP_GAIN)

    @property
    def done(self) -> bool:
        return self.it > self.iterations or self.stopped

    def rows(self) -> list[np.ndarray]:
        x, rows = self.x, [self.x.copy()]
        if self.it < self.iterations:  # the last pass only evaluates the last step
            for j in range(len(x)):
                for s in (1.0, -1.0):
                    xj = x.copy()
                    xj[j] = np.clip(x[j] + s * self.h[j], self.lo[j], self.hi[j])
                    rows.append(xj)
        self._rows = rows
        return rows

    def update(self, zs: list[np.ndarray]) -> None:
        rows = self._rows
        if not float(zs[0] @ zs[0]) < self.best_c and self.it > 0:
            self.radius = self.radius / 2.0  # the step overshot: a smaller trust region
        for r, z in zip(rows, zs):
            c = float(z @ z)
            if c < self.best_c:
                self.best_x, self.best_z, self.best_c = r.copy(), z, c
        self.it += 1
        self.history.append(self.best_c)
        if self.done:
            return
        k = len(self.x)
        self.J = np.column_stack([(zs[1 + 2 * j] - zs[2 + 2 * j]) / max(rows[1 + 2 * j][j] - rows[2 + 2 * j][j], 1e-300)
                                  for j in range(k)])
        h = self.history
        gain = POLISH_STOP_GAIN
        if gain is not None and len(h) >= 3 and h[-3] - h[-1] < gain * np.sqrt(2.0 * zs[0].size):
            self.stopped = True  # the gain rule: the best point and this stencil's Jacobian are the result
            return
        A = self.J.T @ self.J
        lam = 1e-6 * float(np.diag(A).max(initial=1e-300))
        step = -np.linalg.solve(A + lam * np.eye(k), self.J.T @ self.best_z)  # linearised at the best point
        self.x = np.clip(self.best_x + np.clip(step, -self.radius, self.radius), self.lo, self.hi)


def polish_all(starts: list[tuple[str, Any, np.ndarray]],
               evaluate: Callable[[list[tuple[str, np.ndarray]]], list[np.ndarray]],
               iterations: int = ITERATIONS) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, float]]:
    """Polish several candidates (name, class, start) side by side, one batch per iteration;
    per candidate (theta, z, J, chi^2) at the best point found, J the wide central-difference
    Jacobian (n, k) of its last stencil. ``evaluate`` simulates rows (name, theta) into
    normalised residual vectors (Diagnoser._batch_z)."""
    ps = [_Polish(n, c, x0, iterations) for n, c, x0 in starts]
    while not all(p.done for p in ps):
        live = [p for p in ps if not p.done]
        batch = [(p, p.rows()) for p in live]
        zs = evaluate([(p.name, r) for p, rows in batch for r in rows])
        i = 0
        for p, rows in batch:
            p.update(zs[i:i + len(rows)])
            i += len(rows)
    return [(p.best_x, p.best_z, p.J, p.best_c) for p in ps]


def polish(name: str, cls: Any, x0: np.ndarray, evaluate: Callable[[list[tuple[str, np.ndarray]]], list[np.ndarray]],
           iterations: int = ITERATIONS) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """:func:`polish_all` for one candidate."""
    return polish_all([(name, cls, x0)], evaluate, iterations)[0]


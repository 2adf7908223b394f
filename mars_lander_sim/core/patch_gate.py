"""A compiled gate in front of the stepper's patch re-centring (core/stepper.py).

After every control period the stepper asks whether any running sample's footpad (or nozzle
exit) came within its margin of its terrain patch's edge; the exact test (numpy, and the
nozzle position through scipy's rotation) costs ~50 us per period, ~1 ms per landing at a batch
of 50, and almost always answers "no". `all_well_inside` answers the same question in one
compiled pass with a safety band of `BAND` m: True only if every running sample is inside by
more than the band, in which case the exact test would find nothing to re-centre either and is
skipped. Otherwise the stepper runs the exact test, which alone decides what is re-centred,
so the numbers are those of the exact test in every case (the band is ~1e6 times the
rounding difference of the nozzle position computed here, < 1e-15 m, docs/performance.md).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: safety band of the gate, m: far above the ~1e-15 m rounding gap between the nozzle position
#: computed here and through scipy, far below the patch margins (0.16 / 0.30 m)
BAND = 1e-9


@njit(cache=True)
def all_well_inside(p: np.ndarray, org: np.ndarray, half: float, lim: float, status: np.ndarray,
                    running: int, check_nozzle: bool, r: np.ndarray, q: np.ndarray,
                    nozzle: np.ndarray, orgn: np.ndarray, nhalf: float, nlim: float) -> bool:
    """True if every running sample (status == running) has each footpad centre p (N,4,3) m
    within `lim` - BAND of its patch centre org + half (org (N,4,2) m), per axis, and (when
    check_nozzle) its nozzle exit, r + R(q) nozzle (r (N,3) m, q (N,4) xyzw, nozzle (3,) body
    m), within `nlim` - BAND of its nozzle patch centre orgn + nhalf (orgn (N,2) m)."""
    N = p.shape[0]
    lp = lim - BAND
    ln = nlim - BAND
    for n in range(N):
        if status[n] != running:
            continue
        for i in range(4):
            for a in range(2):
                if not abs(p[n, i, a] - (org[n, i, a] + half)) <= lp:
                    return False
        if check_nozzle:
            x, y, z, w = q[n, 0], q[n, 1], q[n, 2], q[n, 3]
            s = 1.0 / (x * x + y * y + z * z + w * w)  # a unit quaternion up to rounding
            r00 = 1.0 - 2.0 * s * (y * y + z * z)
            r01 = 2.0 * s * (x * y - z * w)
            r02 = 2.0 * s * (x * z + y * w)
            r10 = 2.0 * s * (x * y + z * w)
            r11 = 1.0 - 2.0 * s * (x * x + z * z)
            r12 = 2.0 * s * (y * z - x * w)
            nx = r[n, 0] + r00 * nozzle[0] + r01 * nozzle[1] + r02 * nozzle[2]
            ny = r[n, 1] + r10 * nozzle[0] + r11 * nozzle[1] + r12 * nozzle[2]
            if not abs(nx - (orgn[n, 0] + nhalf)) <= ln:
                return False
            if not abs(ny - (orgn[n, 1] + nhalf)) <= ln:
                return False
    return True

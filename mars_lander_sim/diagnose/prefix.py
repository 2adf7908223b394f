"""The shared prefix of a re-simulated touchdown: start a chunk where its terms start to act.

Every batch of the diagnosis re-simulates one touchdown (one LandingConditions) with terms
whose hooks return exact zeros for as long as the term is absent: a force-scan template box
before its start, any friction or soil term before first contact. Up to the first output
interval at which any of a chunk's hooks returns something non-zero, its samples are the
nominal touchdown, to the last bit (the kernel integrates each sample alone, and an exact zero
added to the forces changes nothing). So the chunk is started from the nominal's state at the
last control period before that interval instead of from t = 0.

How: the nominal is stepped once as with extensions (per 0.5 ms output interval, no settled
steps), keeping its snapshot at every interval and its whole Stepper state at every control
period (:class:`Nominal`). For a chunk, fresh copies of its terms are fed the nominal's
snapshots in order, exactly as the Stepper would call them, until one returns a non-zero value
(interval k); the chunk's own terms are fed the snapshots up to the control period c <= k
before it (so that their own state, a rate's history or a slosh mode, is what a full run would
have given them), and its Stepper starts from the nominal's state at c. A term with an
``engine_thrust`` hook, or a state the checkpoint cannot carry, is simulated from t = 0.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


#: hooks fed in the Stepper's order (simchannels.DiagnosisStepper._apply_extensions)
_HOOKS = ("body_wrench", "pad_force", "strut_force")


class _Absent:
    """An extension with no hooks: the nominal is stepped as a run with extensions is."""


class Nominal:
    """The nominal touchdown stepped per output interval: snapshots and control-period states."""

    def __init__(self, stepper_cls: type, cfg: Any, batch: Any, surface: Any) -> None:
        st = stepper_cls(cfg, batch, surface, np.zeros((1, 2)), thrusters_on=False, extensions=[_Absent()],
                         t_end=cfg.sim.t_end)
        self.snaps: list[dict[str, Any]] = []
        st._record_snapshots = self.snaps
        self.states: dict[int, dict[str, Any]] = {}
        zero = np.zeros((1, 10))
        while not st.done:
            self.states[st.interval] = _state(st)
            st.advance(zero)
        st._record_snapshots = None
        self.final_out = {k: v.copy() for k, v in st.out.items()}
        self.n_ctrl = int(st.n_ctrl)


def _state(st: Any) -> dict[str, Any]:
    """Copies of the Stepper's arrays and counters (not its outputs: the final ones hold them)."""
    out: dict[str, Any] = {}
    for name, val in vars(st).items():
        if isinstance(val, np.ndarray):
            out[name] = val.copy()
        elif name in ("k_out", "interval", "patch_refreshes"):
            out[name] = int(val)
    return out


def _tiled(s: dict[str, Any], m: int) -> dict[str, Any]:
    return {k: (np.repeat(v, m, axis=0) if isinstance(v, np.ndarray) and v.ndim >= 1 else v) for k, v in s.items()}


def first_active(nom: Nominal, terms: list[Any], m: int, upto: int | None = None) -> int:
    """The first output interval (< ``upto``) at which any hook of ``terms`` (m rows, fed the
    nominal's snapshots in order, as the Stepper calls them) returns a non-zero value; ``upto``
    (default: the number of intervals) if none does."""
    n = len(nom.snaps) if upto is None else int(upto)
    for j, s in enumerate(nom.snaps[:n]):
        if _rows_hit(terms, _tiled(s, m), m).any():
            return j
    return n


def _rows_hit(terms: list[Any], st: Any, m: int) -> NDArray[np.bool_]:
    """Per row (m,), whether any hook of ``terms`` returns a non-zero value on the snapshot ``st``
    (an output with a leading axis of m is read per row; any other non-zero output hits every row)."""
    hit = np.zeros(m, dtype=bool)
    for term in terms:
        for hook in _HOOKS:
            fn = getattr(term, hook, None)
            if not callable(fn):
                continue
            out = fn(st["t"], st)
            for a in (out if isinstance(out, tuple) else (out,)):
                arr = np.asarray(a, dtype=float)
                if arr.ndim and arr.shape[0] == m:
                    hit |= np.any(arr.reshape(m, -1) != 0.0, axis=1)
                elif np.any(arr != 0.0):
                    hit[:] = True
    return hit


def start_from(nom: Nominal, st: Any, c: int) -> bool:
    """Set the chunk's Stepper ``st`` (m samples, fresh) to the nominal's state at interval c;
    False (st untouched where it matters: the caller steps it from t = 0) if a state does not fit."""
    saved = nom.states.get(c)
    if saved is None:
        return False
    m = st.n
    new: dict[str, Any] = {}
    for name, val in saved.items():
        if not isinstance(val, np.ndarray):
            new[name] = val
            continue
        have = getattr(st, name, None)
        if have is None and name.startswith("_"):  # a cache the fresh Stepper has not built yet
            new[name] = val.copy()
            continue
        if not isinstance(have, np.ndarray):
            return False
        if have.shape == val.shape:
            new[name] = val.copy()
        elif val.shape[0] == 1 and have.shape == (m,) + val.shape[1:]:
            new[name] = np.ascontiguousarray(np.repeat(val, m, axis=0))
        else:
            return False
    for name, val in new.items():
        setattr(st, name, val)
    k = int(saved["k_out"])
    for key, arr in st.out.items():
        arr[:, :k] = nom.final_out[key][:, :k]
    return True


def row_starts(nom: Nominal, terms: list[Any], m: int) -> NDArray[np.intp]:
    """Per row of ``terms`` (fresh objects of m rows), the first output interval at which its
    hooks return a non-zero value, fed the nominal's snapshots in order; one pass for the whole
    batch (rows are independent), ending when every row has acted. 0 for every row when a term
    has an ``engine_thrust`` hook (its nominal input is the Stepper's, not fed here)."""
    n_int = len(nom.snaps)
    start = np.full(m, n_int, dtype=np.intp)
    if _drives_engine(terms):
        return np.zeros(m, dtype=np.intp)
    live = np.ones(m, dtype=bool)
    act = [_active_rows(t, m) for t in terms]
    for j, s in enumerate(nom.snaps):
        # only the terms active in a row still to start: a term at its null adds exact zeros
        # (the plug-in contract), so the others cannot start one (a grid row that never acts,
        # e.g. a thruster term on a rig without thrusters, kept every hook probed to the end)
        use = [t for t, a in zip(terms, act) if (a & live).any()]
        if not use:
            break
        hit = _rows_hit(use, _tiled(s, m), m)
        start[hit & live] = j
        live &= ~hit
        if not live.any():
            break
    return start


def _drives_engine(terms: list[Any]) -> bool:
    """Whether a term has an ``engine_thrust`` hook: its nominal input is the Stepper's, not fed
    here, so its batch is simulated from t = 0."""
    return any(callable(getattr(t, "engine_thrust", None)) for t in terms)


def may_start_late(terms: list[Any], m: int) -> bool:
    """Whether a batch of ``terms`` (fresh objects of m rows) can start later than t = 0: no term
    drives the engine and some row is away from its null (a row at its null adds exact zeros, the
    plug-in contract, so a batch of such rows never acts: it is stepped from t = 0, no nominal needed)."""
    return not _drives_engine(terms) and any(_active_rows(t, m).any() for t in terms)


def _active_rows(term: Any, m: int) -> NDArray[np.bool_]:
    """Rows (m,) in which ``term`` is not at its null (every row if that cannot be read)."""
    th = getattr(term, "theta", None)
    params = getattr(type(term), "params", None)
    if not isinstance(th, np.ndarray) or th.shape[0] != m or params is None or th.ndim != 2 or th.shape[1] != len(params):
        return np.ones(m, dtype=bool)
    null = np.array([float(p.null) for p in params])
    return np.asarray(np.any(th != null, axis=1), dtype=bool)


def period_start(nom: Nominal, first: int) -> int:
    """The control-period interval at or before interval ``first`` (before the last one)."""
    return (min(int(first), len(nom.snaps) - 1) // nom.n_ctrl) * nom.n_ctrl

"""An opt-in instrument: how much each stage of a diagnosis simulates (rows x sample-seconds x CPU).

Inside ``with SimCount(label) as sc:`` every batch (or chunk) the diagnosis Stepper steps
(simchannels._simulate, through its ``COUNT`` hook) is booked to ``label()`` (the stage running,
e.g. scripts/profile_diagnose.py's timer stack): samples, the sample-seconds stepped (samples x
(t_end - the chunk's start: 0, or where prefix.py started it from the nominal)), of them before
each sample's first contact, the physics steps taken (fine ``sim.dt_impact`` steps and coarse
ones, the Stepper's ``n_steps`` counters minus the prefix's), the kernel calls and their CPU s,
the CPU s of the extensions' forces (the compiled laws or the hooks), the samples stepped on the
generic path (the terms' numpy hooks: a plug-in, the decision's own terms) and the
CPU s. :meth:`SimCount.past` gives the sample-seconds stepped beyond a time (e.g. the
recording's last sample on the simulation clock: time that no residual reads). Off (``COUNT`` is
None) nothing is recorded and nothing changes; on, the trajectories are the same (the hook only
reads the Stepper after its run). Times in s, CPU in s of ``time.process_time``.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass, field
from typing import Any, Callable


@dataclass
class Tally:
    """What one stage stepped (sums over its batches)."""

    batches: int = 0
    samples: int = 0
    sample_s: float = 0.0  # sample-seconds stepped, s
    pre_contact_s: float = 0.0  # of them before each sample's first contact, s
    fine_steps: int = 0  # physics steps at sim.dt_impact (summed over samples)
    coarse_steps: int = 0  # physics steps after the impact (sim.dt and the settled ones)
    settled_steps: int = 0  # of them settled steps (one step over several output intervals; off with terms)
    kernel_calls: int = 0
    kernel_s: float = 0.0  # CPU s inside the Stepper's kernel calls (with their Python: patches, checks)
    forces_s: float = 0.0  # CPU s of the extensions' forces per output interval (laws or hooks)
    generic_samples: int = 0  # samples stepped through the terms' numpy hooks
    cpu_s: float = 0.0
    sizes: list[int] = field(default_factory=list)  # samples per stepped batch
    #: term classes stepped (their names, "" for none) -> [samples, sample-seconds]
    classes: dict[str, list[float]] = field(default_factory=dict)


@dataclass
class Record:
    """One stepped batch: the stage, samples, start and end (s, simulation clock), CPU s."""

    label: str
    n: int
    t0: float
    t_end: float
    cpu_s: float


class SimCount:
    """Book every stepped batch to the stage ``label()`` names (module docstring)."""

    def __init__(self, label: Callable[[], str] = lambda: "all") -> None:
        self.label = label
        self.tally: dict[str, Tally] = collections.OrderedDict()
        self.records: list[Record] = []
        self._prev: Any = None

    def __enter__(self) -> SimCount:
        from mars_lander_sim.diagnose import simchannels

        self._prev = simchannels.COUNT
        simchannels.COUNT = self.book
        return self

    def __exit__(self, *exc: Any) -> None:
        from mars_lander_sim.diagnose import simchannels

        simchannels.COUNT = self._prev

    def book(self, st: Any, t0: float, steps0: Any, calls: int, cpu_s: float, kernel_s: float = 0.0,
             forces_s: float = 0.0) -> None:
        """simchannels._simulate's hook: the Stepper ``st`` after its run from ``t0`` (s), its
        ``n_steps`` (N, 4) at the start, the kernel calls, the CPU s of the run, of it in the
        kernel calls and in the extensions' forces."""
        import numpy as np

        label = self.label()
        ta = self.tally.setdefault(label, Tally())
        n = int(st.n)
        t_end = float(st.t)
        steps = np.asarray(st.n_steps) - np.asarray(steps0)
        tc = np.minimum(np.asarray(st.t_contact, dtype=float), t_end)
        ta.batches += 1
        ta.samples += n
        ta.sample_s += n * (t_end - t0)
        ta.pre_contact_s += float(np.clip(tc - t0, 0.0, None).sum())
        ta.fine_steps += int(steps[:, 0].sum())
        ta.coarse_steps += int(steps[:, 1].sum() + steps[:, 2].sum() + steps[:, 3].sum())
        ta.settled_steps += int(steps[:, 2].sum())
        ta.kernel_calls += int(calls)
        ta.kernel_s += kernel_s
        ta.forces_s += forces_s
        if getattr(st, "extensions", None) and getattr(st, "_laws", None) is None:
            ta.generic_samples += n
        ta.cpu_s += cpu_s
        ta.sizes.append(n)
        names = "+".join(sorted({type(e).__name__ for e in getattr(st, "extensions", [])}))
        c = ta.classes.setdefault(names, [0, 0.0])
        c[0] += n
        c[1] += n * (t_end - t0)
        self.records.append(Record(label, n, float(t0), t_end, cpu_s))

    def past(self, t_read: float) -> dict[str, float]:
        """Per stage, the sample-seconds stepped beyond ``t_read`` (s, simulation clock)."""
        out: dict[str, float] = collections.defaultdict(float)
        for r in self.records:
            out[r.label] += r.n * max(0.0, r.t_end - max(r.t0, t_read))
        return dict(out)

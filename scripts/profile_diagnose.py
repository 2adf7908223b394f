#!/usr/bin/env python3
"""Stage-by-stage profile of one diagnosis: wall and CPU s per stage, and its re-simulations.

    python scripts/profile_diagnose.py BAG [--cprofile OUT.prof] [--workers 2] [--kw NAME=VALUE ...] [--json OUT]
    python scripts/profile_diagnose.py --compare BEFORE.json AFTER.json

Loads the kernel (one short simulation, untimed), then runs ``Diagnoser().fit(BAG)`` with the
stages wrapped by timers (exclusive: a stage's time excludes the stages it calls): the model
uncertainty, the whitened box scan, the force scan (its 82 templates), the linear starts, the
grid, the local stage, and the decision's parts. Every ``run_terms`` call is counted against
the stage it runs in (calls, samples, CPU s), the kernel's own CPU s (``kernel.advance``) in
total, and rows that repeat an earlier row exactly (same config object, conditions, plane and
active parameters). Prints a Markdown table. Wrapping by name: a stage renamed or moved by a
later change is simply not listed (its time then counts as "other"). A second table (simcount.py)
gives per stage what it stepped: batches, samples, sample-seconds, physics steps, kernel calls,
samples on the generic (hook) path, and the sample-seconds past the recording's end. ``--kw``: Diagnoser keyword
arguments (numbers, as scripts/bench_diagnose.py's), e.g. ``screen_dt=0`` (no screening model);
the samples run on the screening model (grid.screen_z: a config whose fine scheme is
grid.SCREEN_SCHEME while the diagnosis' own is another) are counted in their own column.
"""
from __future__ import annotations

import argparse
import collections
import importlib
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]

STAGES = (  # (module, attribute, label); a missing one is skipped
    ("mars_lander_sim.diagnose.fitting", "Diagnoser._step_uncertainty", "model uncertainty (step halving, ensemble)"),
    ("mars_lander_sim.diagnose.fitting", "uncertainty_basis", "uncertainty basis"),
    ("mars_lander_sim.diagnose.fitting", "Diagnoser._scan", "whitened box scan"),
    ("mars_lander_sim.diagnose.forcescan", "detect", "force scan (82 templates + scan)"),
    ("mars_lander_sim.diagnose.padforce", "detect", "pad scan (padforce.py)"),
    ("mars_lander_sim.diagnose.fitting", "effect_onset", "effect onset"),
    ("mars_lander_sim.diagnose.fitting", "linear_starts", "linear starts (finite differences)"),
    ("mars_lander_sim.diagnose.sensorscan", "detect", "sensor glitch scan (sensorscan.py)"),
    ("mars_lander_sim.diagnose.fitting", "Diagnoser._fit_candidates", "grid"),
    ("mars_lander_sim.diagnose.fitting", "run_problems", "local stage (least_squares)"),
    ("mars_lander_sim.diagnose.configfit", "refine", "decide: polish + exact config forms"),
    ("mars_lander_sim.diagnose.fitting", "acceptance", "decide: acceptance"),
    ("mars_lander_sim.diagnose.decide", "acceptance", "decide: acceptance"),
    ("mars_lander_sim.diagnose.acceptance", "separation", "decide: separation"),
    ("mars_lander_sim.diagnose.sparse", "propose_term", "decide: proposal"),
    ("mars_lander_sim.diagnose.holdpropose", "fit_hold", "decide: held-force proposal (holdpropose.py)"),
    ("mars_lander_sim.diagnose.padlocal", "refine", "decide: pad-local evidence (padlocal.py)"),
    ("mars_lander_sim.diagnose.padnormal", "refine", "decide: pad-normal scan (padnormal.py)"),
    ("mars_lander_sim.diagnose.fitting", "Diagnoser._decide", "decide: the rest"),
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", type=Path, nargs="?")
    ap.add_argument("--compare", type=Path, nargs=2, metavar=("BEFORE", "AFTER"),
                    help="print two --json outputs side by side (no diagnosis)")
    ap.add_argument("--cprofile", type=Path, help="also write a cProfile (process time) here")
    ap.add_argument("--workers", type=int, default=1, help="processes (simpool.py; default 1)")
    ap.add_argument("--json", type=Path, help="also write the figures (both tables) here as JSON")
    ap.add_argument("--kw", nargs="*", default=[], metavar="NAME=VALUE", help="Diagnoser keyword arguments (numbers)")
    args = ap.parse_args()
    if args.compare:
        compare(*args.compare)
        return 0
    if args.bag is None:
        ap.error("a BAG (or --compare BEFORE AFTER)")
    kw: dict[str, Any] = {}
    for item in args.kw:
        name, _, value = item.partition("=")
        kw[name] = int(value) if value.lstrip("-").isdigit() else float(value)
    sys.path.insert(0, str(ROOT))
    os.environ["MARS_LANDER_DIAGNOSE_WORKERS"] = str(args.workers)

    import numpy as np

    from mars_lander_sim.core.conditions import LandingConditions
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.core.model import kernel as K
    from mars_lander_sim.diagnose import fitting, simchannels as sc

    cfg = sc.rig_config(load_lander_config(), {"environment": {"gravity": 9.81, "engine": False}}, 5e-5, 5e-4, 0.05, 5e-4)
    try:
        sc.run_terms(cfg, LandingConditions(v_x=3.0), (0.0, 0.0), [], 1)
    except Exception:  # noqa: BLE001  (a 50 ms run may end before contact: the kernel is loaded)
        pass
    try:
        from mars_lander_sim.diagnose import simpool
        simpool.ready()
        k0 = simpool.worker_cpu_s()
    except ImportError:
        simpool, k0 = None, 0.0  # type: ignore[assignment]

    stack = ["other"]
    stages: dict[str, list[float]] = collections.OrderedDict()  # label -> [wall, cpu]
    sims: dict[str, list[float]] = collections.defaultdict(lambda: [0, 0, 0.0, 0])  # label -> [calls, samples, cpu, screening]
    seen: dict[Any, str] = {}
    dups: collections.Counter[str] = collections.Counter()
    kern = [0.0, 0]

    def book(label: str, w: float, c: float) -> None:
        s = stages.setdefault(label, [0.0, 0.0])
        s[0] += w
        s[1] += c

    def timer(fn: Callable[..., Any], label: str) -> Callable[..., Any]:
        def inner(*a: Any, **k: Any) -> Any:
            stack.append(label)
            w0, c0 = time.perf_counter(), time.process_time()
            try:
                return fn(*a, **k)
            finally:
                w, c = time.perf_counter() - w0, time.process_time() - c0
                stack.pop()
                book(label, w, c)
                book(stack[-1], -w, -c)  # exclusive times
        return inner

    for modname, attr, label in STAGES:
        try:
            mod: Any = importlib.import_module(modname)
        except ImportError:
            continue
        owner, name = (getattr(mod, attr.split(".")[0], None), attr.split(".")[1]) if "." in attr else (mod, attr)
        if owner is not None and callable(getattr(owner, name, None)):
            setattr(owner, name, timer(getattr(owner, name), label))

    real_rt = sc.run_terms
    from mars_lander_sim.diagnose.grid import SCREEN_SCHEME as screen_scheme
    d_scheme = load_lander_config().sim.fine_scheme

    def run_terms(cfg: Any, conditions: Any, plane: Any, terms: Any, n: int, *a: Any, **k: Any) -> Any:
        single = not isinstance(conditions, (list, tuple))
        for i in range(n):
            act = tuple((cls.__name__, np.asarray(th, float).reshape(n, -1)[i].tobytes()) for cls, th in terms
                        if not np.array_equal(np.asarray(th, float).reshape(n, -1)[i], [p.null for p in cls.params]))
            key = (id(cfg), repr(conditions if single else conditions[i]), tuple(plane), act)
            if key in seen:
                dups[stack[-1]] += 1
            else:
                seen[key] = stack[-1]
        c0 = time.process_time()
        out = real_rt(cfg, conditions, plane, terms, n, *a, **k)
        s = sims[stack[-1]]
        s[0] += 1
        s[1] += n
        s[2] += time.process_time() - c0
        if getattr(cfg.sim, "fine_scheme", None) == screen_scheme != d_scheme:
            s[3] += n
        return out

    for modname in ("mars_lander_sim.diagnose.simchannels", "mars_lander_sim.diagnose.fitting",
                    "mars_lander_sim.diagnose.configfit",
                    "mars_lander_sim.diagnose.decide", "mars_lander_sim.diagnose.acceptance"):
        try:
            m = importlib.import_module(modname)
        except ImportError:
            continue
        if hasattr(m, "run_terms"):
            m.run_terms = run_terms  # type: ignore[attr-defined]
    real_adv = K.advance

    def advance(*a: Any) -> Any:
        c0 = time.process_time()
        try:
            return real_adv(*a)
        finally:
            kern[0] += time.process_time() - c0
            kern[1] += 1

    K.advance = advance  # type: ignore[assignment]  # (a timing wrapper of the compiled step)

    from mars_lander_sim.diagnose.simcount import SimCount

    counter = SimCount(lambda: stack[-1])
    counter.__enter__()
    prof = None
    if args.cprofile:
        import cProfile
        prof = cProfile.Profile(time.process_time)
    w0, c0 = time.perf_counter(), time.process_time()
    if prof is not None:
        prof.enable()
    d = fitting.Diagnoser(**kw).fit(args.bag)
    if prof is not None:
        prof.disable()
        prof.dump_stats(str(args.cprofile))
    W, C = time.perf_counter() - w0, time.process_time() - c0
    counter.__exit__()
    wk = simpool.worker_cpu_s() - k0 if simpool is not None else 0.0
    book("other", W - sum(v[0] for v in stages.values()), C - sum(v[1] for v in stages.values()))
    print(f"{args.bag}: verdict {d.verdict_}, best {(d.best_ or {}).get('name')}; wall {W:.1f} s, CPU {C:.1f} s "
          f"(+ worker {wk:.1f} s); kernel.advance {kern[0]:.1f} CPU s in {kern[1]} calls (this process)")
    print("| stage | wall s | CPU s | re-simulations | samples | of them screening | their CPU s | repeated rows |")
    print("|---|---|---|---|---|---|---|---|")
    for label, (w, c) in stages.items():
        s = sims.get(label, [0, 0, 0.0, 0])
        print(f"| {label} | {w:.2f} | {c:.2f} | {int(s[0])} | {int(s[1])} | {int(s[3])} | {s[2]:.2f} | {dups.get(label, 0)} |")
    tot = [sum(v[i] for v in sims.values()) for i in range(4)]
    print(f"| all | {W:.2f} | {C:.2f} | {int(tot[0])} | {int(tot[1])} | {int(tot[3])} | {tot[2]:.2f} | {sum(dups.values())} |")
    print_steps(counter, d)
    if args.json:
        import json
        args.json.write_text(json.dumps({"bag": str(args.bag), "cpu_s": C, "wall_s": W, "kernel_s": kern[0],
                                         "kernel_calls": kern[1], "stages": {k: v[1] for k, v in stages.items()},
                                         "steps": {k: vars(v) for k, v in counter.tally.items()}}, indent=1))
    return 0


def print_steps(counter: Any, d: Any) -> None:
    """The second table: per stage what it stepped (simcount.py), and the time past the record."""
    t_read = max(float(c.t[-1]) for c in d.recording_.channels.values()) - float(d.alignment_.offset)
    past = counter.past(t_read)
    print(f"\nstepped (simcount.py; the record ends at t = {t_read:.4f} s on the simulation clock)")
    print("| stage | batches | samples | median batch | sample-s | before contact | fine steps | coarse steps "
          "| kernel calls | kernel CPU s | forces CPU s | generic samples | CPU s stepping | us per fine step "
          "| sample-s past the record |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    tot = [0.0] * 11
    for label, t in counter.tally.items():
        row = [t.batches, t.samples, t.sample_s, t.pre_contact_s, t.fine_steps, t.coarse_steps, t.kernel_calls,
               t.kernel_s, t.forces_s, t.generic_samples, t.cpu_s]
        tot = [a + b for a, b in zip(tot, row)]
        med = sorted(t.sizes)[len(t.sizes) // 2] if t.sizes else 0
        us = 1e6 * t.cpu_s / max(t.fine_steps, 1)
        print(f"| {label} | {t.batches} | {t.samples} | {med} | {t.sample_s:.1f} | {t.pre_contact_s:.2f} | {t.fine_steps} "
              f"| {t.coarse_steps} | {t.kernel_calls} | {t.kernel_s:.2f} | {t.forces_s:.2f} | {t.generic_samples} "
              f"| {t.cpu_s:.2f} | {us:.1f} | {past.get(label, 0.0):.2f} |")
    us = 1e6 * tot[10] / max(tot[4], 1)
    print(f"| all | {int(tot[0])} | {int(tot[1])} | | {tot[2]:.1f} | {tot[3]:.2f} | {int(tot[4])} | {int(tot[5])} "
          f"| {int(tot[6])} | {tot[7]:.2f} | {tot[8]:.2f} | {int(tot[9])} | {tot[10]:.2f} | {us:.1f} | {sum(past.values()):.2f} |")
    print("\n| stage | term classes stepped | samples | sample-s |\n|---|---|---|---|")
    for label, t in counter.tally.items():
        for names, (k, ss) in sorted(t.classes.items(), key=lambda kv: -kv[1][1]):
            print(f"| {label} | {names or '(none)'} | {int(k)} | {ss:.1f} |")


def compare(before: Path, after: Path) -> None:
    """Two ``--json`` profiles side by side: per stage CPU s, samples, sample-seconds, generic samples."""
    import json

    a, b = json.loads(before.read_text()), json.loads(after.read_text())
    print(f"{a['bag']}: CPU {a['cpu_s']:.1f} / {b['cpu_s']:.1f} s; kernel.advance {a['kernel_s']:.1f} / {b['kernel_s']:.1f} s "
          f"in {a['kernel_calls']} / {b['kernel_calls']} calls (before / after)")
    print("| stage | CPU s | samples | sample-s | generic samples | CPU s stepping |\n|---|---|---|---|---|---|")
    for label in dict.fromkeys(list(a["stages"]) + list(b["stages"])):
        sa, sb = a["steps"].get(label, {}), b["steps"].get(label, {})
        cells = [f"{a['stages'].get(label, 0.0):.2f} / {b['stages'].get(label, 0.0):.2f}"]
        for key, fmt in (("samples", "{:.0f}"), ("sample_s", "{:.1f}"), ("generic_samples", "{:.0f}"), ("cpu_s", "{:.2f}")):
            cells.append(f"{fmt.format(sa.get(key, 0))} / {fmt.format(sb.get(key, 0))}")
        print(f"| {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    raise SystemExit(main())

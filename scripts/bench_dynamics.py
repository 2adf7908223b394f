#!/usr/bin/env python3
"""Benchmark the touchdown dynamics.

Default: one 10 s landing at the paper's 1 ms output step, then a batch of dispersed landings
on a plane, each timed in this one run; prints landings per second.

--levers: the speed levers of issue 13 measured side by side in one run, on the same batch of
default-campaign samples (real terrain, thrusters on): the old numerics first, then each lever
added in turn; every configuration runs `--repeat` times interleaved with the others and the
fastest CPU time (time.process_time, this process only) counts. Prints CPU s per landing, the
ratio to the old numerics and the largest change of each observation against the old numerics.

    python scripts/bench_dynamics.py [--batch 100] [--t-end 10]
    python scripts/bench_dynamics.py --levers [--batch 20] [--repeat 2]
    NUMBA_DISABLE_CACHING=1 python scripts/bench_dynamics.py --asm
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mars_lander_sim.core import stepper as stepper_module  # noqa: E402
from mars_lander_sim.core.conditions import FIELDS, ConditionsBatch, LandingConditions  # noqa: E402
from mars_lander_sim.core.config import load_lander_config  # noqa: E402
from mars_lander_sim.core.criteria import observations  # noqa: E402
from mars_lander_sim.core import simulate as simulate_module  # noqa: E402
from mars_lander_sim.core.simulate import simulate  # noqa: E402
from mars_lander_terrain.surface import PlaneSurface  # noqa: E402

#: the numerics before issue 13 (config/lander.yaml at f2824c1) and the 1.6 m footpad patches
OLD = {"sim.integrator": "explicit", "sim.dt": 2.0e-4, "sim.impact_window": 1.0, "sim.contact_power": "pow",
       "sim.recontact_hold": 0.0}
#: each lever added to the previous ones: (label, config overrides, footpad patch half size m)
LEVERS_ALL: list[tuple[str, dict[str, Any], float]] = [
    ("old numerics (explicit gear, dt 2e-4, window 1 s, pow, 1.6 m patches)", OLD, 0.80),
    ("+ 0.6 m footpad patches", OLD, 0.30),
    ("+ stiff-implicit gear, dt 1e-3", {**OLD, "sim.integrator": "stiff_implicit", "sim.dt": 1e-3}, 0.30),
    ("+ fine step again after a fall / crush (0.2 s)", {**OLD, "sim.integrator": "stiff_implicit", "sim.dt": 1e-3,
                                                        "sim.recontact_hold": 0.2}, 0.30),
    ("+ impact window 1.0 -> 0.5 s", {**OLD, "sim.integrator": "stiff_implicit", "sim.dt": 1e-3,
                                      "sim.recontact_hold": 0.2, "sim.impact_window": 0.5}, 0.30),
    ("+ delta^eps table (= config/lander.yaml)", {}, 0.30),
]
#: issue 13, this session: the fine step only while an impact goes on (a footpad falling or
#: penetrating faster than sim.recontact_speed, a strut crushing or a rod yielding that fast),
#: for sim.recontact_hold after the last such instant; the fixed window after first contact shortened
LA = {"sim.recontact_lookahead": 0.02}
IMP = {"sim.impact_integrator": "stiff_implicit"}
S0 = {"sim.dt_settled": 0.0}
NEW_LEVERS: list[tuple[str, dict[str, Any], float]] = [
    ("old numerics (explicit gear, dt 2e-4, window 1 s, pow, 1.6 m patches)", OLD, 0.80),
    ("session 4 start (no settled step)", S0, 0.30),
    ("+ settled step 5 ms (config/lander.yaml)", {}, 0.30),
    ("  settled step 10 ms (rejected: a burst in one sample)", {"sim.dt_settled": 0.01}, 0.30),
    ("  + impact rule with look-ahead 0.02 s", LA, 0.30),
    ("  + look-ahead, window 0.3 s, hold 0.1 s", {**LA, "sim.impact_window": 0.3, "sim.recontact_hold": 0.1}, 0.30),
    ("  + look-ahead, window 0.2 s, hold 0.1 s", {**LA, "sim.impact_window": 0.2, "sim.recontact_hold": 0.1}, 0.30),
]
#: session 5: the impact step against a converged solution (docs/performance.md, "The kernel,
#: session 5"); "par.impact_friction" sets the kernel slot directly (its config field,
#: sim.impact_friction, is proposed, not in core/config.py yet)
FRIC = {"par.impact_friction": 1.0}
S5_LEVERS: list[tuple[str, dict[str, Any], float]] = [
    ("current (explicit gear, frozen friction, dt_impact 5e-5)", {}, 0.30),
    ("  dt_impact 1e-4", {"sim.dt_impact": 1e-4}, 0.30),
    ("  dt_impact 2e-4", {"sim.dt_impact": 2e-4}, 0.30),
    ("  recontact look-ahead 0.02 s", LA, 0.30),
    ("end-of-step friction (Newton), dt_impact 5e-5", FRIC, 0.30),
    ("end-of-step friction, dt_impact 1e-4", {**FRIC, "sim.dt_impact": 1e-4}, 0.30),
    ("end-of-step friction, dt_impact 2e-4", {**FRIC, "sim.dt_impact": 2e-4}, 0.30),
]
#: session 7: the recontact holds on a longer step (docs/performance.md, "The fine steps, session 7")
HOLD2 = {"sim.recontact_dt": 2e-4}
T3 = {**HOLD2, "sim.recontact_friction": "implicit", "sim.crush_fine_hold": 0.02, "sim.sink_fine": True}
S7_LEVERS: list[tuple[str, dict[str, Any], float]] = [
    ("current (session 6 stepping)", {}, 0.30),
    ("  holds on explicit 2e-4 s (fails 100-299)", HOLD2, 0.30),
    ("  T3: + end-of-step friction, fine step re-armed on crush / sinking 0.02 s", T3, 0.30),
]
OBS = ("l_min", "h_min", "alpha_e_max", "d_s_max", "a_max", "psi")
SCALE = (1e3, 1e3, float(np.rad2deg(1.0)), 1e3, 1.0, float(np.rad2deg(1.0)))
UNIT = ("mm", "mm", "deg", "mm", "m/s2", "deg")


def _campaign_batch(n: int, samples: list[int] | None = None) -> tuple[Any, Any, Any]:
    """(conditions, sites, surface) of default-campaign samples 0..n-1 (or the listed ones)."""
    from mars_lander_sim.campaign.config import load_campaign_config
    from mars_lander_sim.campaign.engine import build_terrain
    from mars_lander_sim.campaign.seeds import draw_samples
    from mars_lander_sim.campaign.table import CONDITION_FIELDS

    idx = list(range(n)) if samples is None else samples
    cfg = load_campaign_config(None, samples=max(idx) + 1, workers=1)
    d = draw_samples(cfg, idx)
    cb = ConditionsBatch(**{f: np.asarray(d.values[f], dtype=float) for f in CONDITION_FIELDS})
    return cb, d.site_xy, build_terrain(cfg)


class _Counted(stepper_module.Stepper):
    """The stepper, remembering its instances (for the physics steps each took)."""

    made: list[Any] = []
    par_over: dict[str, float] = {}  # kernel slots set directly ("par.NAME" in a lever's overrides)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        from mars_lander_sim.core.model.params import SLOT

        for name, val in _Counted.par_over.items():
            self.par[SLOT[name]] = val
        _Counted.made.append(self)


simulate_module.Stepper = _Counted  # type: ignore[misc]


def levers(batch: int, repeat: int, table: list[tuple[str, dict[str, Any], float]] | None = None,
           arm: bool = True) -> None:
    LEVERS = LEVERS_ALL if table is None else table
    cond, sites, surface = _campaign_batch(batch)
    base = load_lander_config()
    best = [np.inf] * len(LEVERS)
    obs: list[np.ndarray] = [np.empty(0)] * len(LEVERS)
    steps: list[np.ndarray] = [np.zeros(4)] * len(LEVERS)
    one = ConditionsBatch(**{f: getattr(cond, f)[:1] for f in FIELDS})
    for _ in range(repeat):
        for k, (_, over_all, half) in enumerate(LEVERS):
            over = {key: v for key, v in over_all.items() if not key.startswith("par.")}
            _Counted.par_over = {key[4:]: v for key, v in over_all.items() if key.startswith("par.")}
            cfg = base.with_updates(**over) if over else base
            stepper_module.PATCH_HALF = half
            simulate(cfg, one, surface, sites[:1], t_end=0.05)  # compile / load the kernel cache
            t0 = time.process_time()
            _Counted.made.clear()
            tr = simulate(cfg, cond, surface, sites, thrusters_on=arm)
            steps[k] = _Counted.made[-1].n_steps.mean(axis=0)
            o = observations(tr, surface, cfg)
            best[k] = min(best[k], (time.process_time() - t0) / batch)
            obs[k] = np.column_stack([getattr(o, f) for f in OBS]) * np.asarray(SCALE)
    stepper_module.PATCH_HALF = 0.30
    _Counted.par_over = {}
    print(f"levers on {batch} default-campaign samples (thrusters {'on' if arm else 'off'}), best of {repeat} interleaved runs, "
          "CPU s per landing incl. set-up, terrain patches and the observations")
    for k, (label, _, _) in enumerate(LEVERS):
        dev = np.nanmax(np.abs(obs[k] - obs[0]), axis=0)
        devs = ", ".join(f"{n} {d:.3g} {u}" for n, d, u in zip(OBS, dev, UNIT))
        print(f"{label:70s} {best[k]:.4f} s  x{best[0] / best[k]:.2f}  steps {steps[k][0]:.0f} fine + "
              f"{steps[k][1]:.0f} + {steps[k][2]:.0f} settled + {steps[k][3]:.0f} recontact   max change: {devs}")


#: the issue-14 physics switches (config/lander.yaml), each alone and both, against both off
SWITCHES: list[tuple[str, dict[str, Any]]] = [
    ("both off", {"secondary_strut.end_stop_stiffness": 0.0, "contact.nozzle_contact": False}),
    ("strut end stop only", {"secondary_strut.end_stop_stiffness": 2.0e7, "contact.nozzle_contact": False}),
    ("nozzle contact only", {"secondary_strut.end_stop_stiffness": 0.0, "contact.nozzle_contact": True}),
    ("both on", {"secondary_strut.end_stop_stiffness": 2.0e7, "contact.nozzle_contact": True}),
]
TOL = (1.0, 1.0, 0.1, 1.0, 0.01, 0.1)  # the equal-physics tolerances (mm, mm, deg, mm, relative, deg)


def switches(n: int, batch: int, samples: list[int] | None = None) -> None:
    """Where the strut end stop and the nozzle contact act on default-campaign samples 0..n-1,
    both arms: landings whose observations move beyond the equal-physics tolerances, verdict
    changes, and the off run's landings past the stroke table / with the nozzle below ground."""
    cond, sites, surface = _campaign_batch(n, samples)
    n = len(cond)
    base = load_lander_config()
    which = f"0..{n - 1}" if samples is None else str(samples)
    print(f"issue-14 switches on default-campaign samples {which}, both arms, batches of {batch}")
    for on in (True, False):
        res = []
        for _, over in SWITCHES:
            cfg = base.with_updates(**over)
            rows, fails, cpu = [], [], 0.0
            for i in range(0, n, batch):
                sl = slice(i, min(n, i + batch))
                cb = ConditionsBatch(**{f: getattr(cond, f)[sl] for f in FIELDS})
                t0 = time.process_time()
                tr = simulate(cfg, cb, surface, sites[sl], thrusters_on=on)
                o = observations(tr, surface, cfg)
                cpu += time.process_time() - t0
                rows.append(np.column_stack([getattr(o, f) for f in OBS]) * np.asarray(SCALE))
                fails.append(np.asarray(o.failure).astype(str))
            res.append((np.concatenate(rows), np.concatenate(fails), cpu / n))
        o0, f0, _ = res[0]
        past = int(np.sum(o0[:, 3] > 130.0 + 1e-6))
        below = int(np.sum(o0[:, 1] < 0.0))
        print(f"thrusters {'on' if on else 'off'}: switches off: {past} landings past 130 mm of stroke, "
              f"{below} with H_min < 0")
        for (label, _), (ob, fb, cpu) in zip(SWITCHES, res):
            d = np.abs(ob - o0)
            tol = np.asarray(TOL) * np.where(np.arange(6) == 4, np.abs(o0[:, 4:5]), 1.0)
            moved = np.flatnonzero(np.any(d > tol, axis=1))
            flips = np.flatnonzero(fb != f0)
            print(f"  {label:22s} {cpu:.4f} CPU s/landing; beyond tolerance in {moved.size} landings {moved.tolist()}, "
                  f"verdict changes {[(int(k), f0[k], fb[k]) for k in flips]}; H_min < 0 in {int(np.sum(ob[:, 1] < 0))}; "
                  f"max D_S {ob[:, 3].max():.1f} mm, min H_min {ob[:, 1].min():.1f} mm")


def asm_counts() -> None:
    """Instructions of the compiled `advance`: scalar (sd) and packed (pd) double arithmetic."""
    import re

    from mars_lander_sim.core.model import kernel as K

    simulate(load_lander_config(), LandingConditions(v_x=2.0), PlaneSurface(0.0, 0.0), t_end=0.02)
    asm = "\n".join(K.advance.inspect_asm().values())
    ins = re.findall(r"^\s+(v?[a-z0-9]+)\s", asm, re.M)
    pat = r"v?(add|sub|mul|div|fmadd\w*|fmsub\w*|fnmadd\w*|fnmsub\w*|sqrt|min|max)"
    scalar = sum(1 for i in ins if re.match(pat + "sd$", i))
    packed = sum(1 for i in ins if re.match(pat + "pd$", i))
    print(f"advance: {len(ins)} instructions, scalar double arithmetic {scalar}, packed double arithmetic {packed}")


def _arith_counts(fn: Any) -> str:
    """Scalar (sd) and packed (pd) double arithmetic, gathers and ymm/zmm use in fn's machine code."""
    import re

    asm = "\n".join(fn.inspect_asm().values())
    ins = re.findall(r"^\s+(v?[a-z0-9]+)\s", asm, re.M)
    pat = r"v?(add|sub|mul|div|fmadd\w*|fmsub\w*|fnmadd\w*|fnmsub\w*|sqrt|min|max)"
    scalar = sum(1 for i in ins if re.match(pat + "sd$", i))
    packed = sum(1 for i in ins if re.match(pat + "pd$", i))
    gathers = sum(1 for i in ins if "gather" in i)
    return (f"{len(ins)} instructions, scalar {scalar}, packed {packed}, gathers {gathers}, "
            f"ymm {len(re.findall('%ymm', asm))}, zmm {len(re.findall('%zmm', asm))}")


def simd() -> None:
    """Lever 3: can numba/LLVM pack the 19-point disc? Three forms of its two passes, timed in a
    compiled loop (ns per 19-point pass) with their instruction counts: the bilinear height pass
    as in the kernel (branches), branch-free (min/max clamps, flat index, no early exit), and
    the Eq. 2 elastic pass over all 19 points with masks (exp/log) against the kernel's
    branch-and-pow form over the touching points only."""
    import math

    from numba import njit

    from mars_lander_sim.core.model.forces import FASTMATH as FM

    @njit(fastmath=FM)
    def heights_branchy(n: int, H: Any, org: Any, res: float, off: Any, out: Any) -> float:
        ny, nx = H.shape
        s = 0.0
        for r in range(n):
            px = 0.3 + 1e-6 * (r % 7)
            for m in range(off.shape[0]):
                u = (px + off[m, 0] - org[0]) / res
                v = (0.3 + off[m, 1] - org[1]) / res
                if u < 0.0:
                    u = 0.0
                elif u > nx - 1.000001:
                    u = nx - 1.000001
                if v < 0.0:
                    v = 0.0
                elif v > ny - 1.000001:
                    v = ny - 1.000001
                i = int(u)
                j = int(v)
                fu = u - i
                fv = v - j
                h = ((1 - fu) * (1 - fv) * H[j, i] + fu * (1 - fv) * H[j, i + 1] + (1 - fu) * fv * H[j + 1, i]
                     + fu * fv * H[j + 1, i + 1])
                out[m] = -h
                if h > 0.0:
                    s += h
        return s

    @njit(fastmath=FM)
    def heights_branch_free(n: int, Hf: Any, nx: int, org: Any, res: float, ox: Any, oy: Any, out: Any) -> float:
        s = 0.0
        umax = nx - 1.000001
        for r in range(n):
            px = 0.3 + 1e-6 * (r % 7)
            for m in range(ox.shape[0]):
                u = min(max((px + ox[m] - org[0]) / res, 0.0), umax)
                v = min(max((0.3 + oy[m] - org[1]) / res, 0.0), umax)
                i = int(u)
                j = int(v)
                fu = u - i
                fv = v - j
                k = j * nx + i
                h = (1 - fu) * ((1 - fv) * Hf[k] + fv * Hf[k + nx]) + fu * ((1 - fv) * Hf[k + 1] + fv * Hf[k + nx + 1])
                out[m] = -h
                s += max(h, 0.0)
        return s

    @njit(fastmath=FM)
    def elastic_masks(n: int, gap: Any, w: Any, out: Any) -> float:
        s = 0.0
        for r in range(n):
            gap[0] = -1e-3 * (r % 5)
            for m in range(gap.shape[0]):
                d = max(-gap[m], 0.0)
                f = w[m] * 4.88e7 * math.exp(3.43 * math.log(d + 1e-300))
                out[m] = f
                s += f
        return s

    @njit(fastmath=FM)
    def elastic_branchy(n: int, gap: Any, w: Any, out: Any) -> float:
        s = 0.0
        for r in range(n):
            gap[0] = -1e-3 * (r % 5)
            for m in range(gap.shape[0]):
                d = -gap[m]
                if d <= 0.0:
                    continue
                f = w[m] * 4.88e7 * d ** 3.43
                out[m] = f
                s += f
        return s

    geo = stepper_module.build_geometry(load_lander_config())
    off = np.ascontiguousarray(geo.disc_offsets)
    rng = np.random.default_rng(0)
    H = rng.normal(0.0, 0.01, (49, 49))
    org = np.zeros(2)
    out = np.zeros(off.shape[0])
    gap = -np.abs(rng.normal(0.0, 0.01, off.shape[0]))
    w = np.ascontiguousarray(geo.disc_weights)
    n = 2_000_000
    runs = (("heights, as in the kernel (branches)", heights_branchy, (H, org, 0.0125, off, out)),
            ("heights, branch-free, flat index", heights_branch_free,
             (H.ravel().copy(), 49, org, 0.0125, off[:, 0].copy(), off[:, 1].copy(), out)),
            ("Eq. 2 elastic, all points, masks", elastic_masks, (gap.copy(), w, out)),
            ("Eq. 2 elastic, touching points, pow", elastic_branchy, (gap.copy(), w, out)))
    print(f"19-point disc passes, compiled loop of {n} passes (process CPU time)")
    for label, fn, args in runs:
        fn(10, *args)
        t0 = time.process_time()
        fn(n, *args)
        ns = (time.process_time() - t0) / n * 1e9
        print(f"  {label:40s} {ns:6.1f} ns/pass   {_arith_counts(fn)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, default=None)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--levers", action="store_true", help="the issue-13 levers side by side")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--set", choices=("all", "new", "s5", "s7"), default="all",
                    help="with --levers: all levers since the old code, or the old, the current and this session's")
    ap.add_argument("--off", action="store_true", help="with --levers: the thrusters-off arm")
    ap.add_argument("--asm", action="store_true",
                    help="count scalar and packed double arithmetic in the kernel's machine code "
                         "(run with NUMBA_DISABLE_CACHING=1: cached code cannot be inspected)")
    ap.add_argument("--switches", type=int, default=0, metavar="N",
                    help="where the issue-14 switches (strut end stop, nozzle contact) act on N campaign samples")
    ap.add_argument("--samples", default="", help="with --switches: these campaign samples (comma list) instead")
    ap.add_argument("--simd", action="store_true", help="lever 3: packed arithmetic in the disc passes")
    a = ap.parse_args()
    if a.simd:
        simd()
        return
    if a.switches or a.samples:
        listed = [int(x) for x in a.samples.split(",")] if a.samples else None
        switches(a.switches, a.batch or 25, listed)
        return
    if a.asm:
        asm_counts()
        return
    if a.levers:
        levers(a.batch or 20, a.repeat, {"all": None, "new": NEW_LEVERS, "s5": S5_LEVERS, "s7": S7_LEVERS}[a.set], not a.off)
        return
    cfg = load_lander_config()
    surf = PlaneSurface(np.deg2rad(5.0), 0.0)
    t0 = time.perf_counter()
    simulate(cfg, LandingConditions(v_x=2.0), surf, t_end=0.05)  # compile / load the kernel cache
    t_compile = time.perf_counter() - t0
    t0 = time.perf_counter()
    tr = simulate(cfg, LandingConditions(v_h=0.8, v_x=2.2, theta_y_deg=2.0), surf, t_end=a.t_end)
    t_one = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    n = a.batch or 100
    d = {f: np.zeros(n) for f in FIELDS}
    d.update(v_h=rng.uniform(0, 1.5, n), beta_v_deg=rng.uniform(0, 360, n), v_x=rng.normal(2.2, 0.3, n),
             theta_x_deg=rng.normal(0, 2, n), theta_y_deg=rng.normal(0, 2, n), theta_z_deg=rng.normal(0, 2, n))
    t0 = time.perf_counter()
    simulate(cfg, ConditionsBatch(**d), surf, t_end=a.t_end)
    t_batch = time.perf_counter() - t0
    print(f"kernel load/compile: {t_compile:.2f} s")
    print(f"one {a.t_end:g} s landing ({tr.t.size} outputs at {cfg.sim.output_dt * 1e3:g} ms, "
          f"dt {cfg.sim.dt_impact:g}/{cfg.sim.dt:g} s, {cfg.sim.integrator}): {t_one:.2f} s wall = "
          f"{1 / t_one:.2f} landings/s, {a.t_end / t_one:.1f} sim s per wall s")
    print(f"batch of {n}: {t_batch:.2f} s wall = {n / t_batch:.2f} landings/s on one core "
          f"(ratio batch/one per landing: {t_batch / n / t_one:.2f})")


if __name__ == "__main__":
    main()

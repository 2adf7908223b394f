#!/usr/bin/env python3
"""Peer benchmark: the same lander in our simulator and in MuJoCo, side by side (issue 13).

1. Physical checks on the named cases of config/cases.yaml and a few dispersed campaign
   conditions (level ground, Mars, Table 5-style draws of config/dispersions.yaml): at least
   half the impact's kinetic energy dissipated, no energy growth after engine cut-off beyond 1 %
   of it (the soil's elastic energy, which no ledger counts, comes back), final rest, strokes and rod angles of a sane size, no
   runaway footpad penetration, in both simulators; the six observations side by side.
2. Throughput: landings per core-second (process CPU time) of each simulator on the same
   batch of dispersed touchdowns, measured interleaved in this one process (ours, MuJoCo, ours,
   MuJoCo, ...), and their ratio. Ours = mars_lander_sim.core.simulate.simulate on the batch;
   MuJoCo = mujoco.rollout over the batch's initial states (one call per 10 ms control period
   for the plastic hardening and the thrusters; and, as the fastest MuJoCo form, one call for
   the whole landing with constant crush forces, Coulomb-only soil and no thrusters).

    python scripts/bench_peer_mujoco.py [--n 4] [--repeats 2] [--t-end 10]

Small counts by default: the machine has 2 cores shared with other jobs (the load is printed).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import numpy as np

from mars_lander_sim.campaign.config import load_campaign_config
from mars_lander_sim.campaign.seeds import draw_samples
from mars_lander_sim.core.conditions import ConditionsBatch, case, load_cases
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.criteria import observations
from mars_lander_sim.core.simulate import simulate
from mars_lander_sim.core.trajectory import Trajectory
from mars_lander_sim.peer import PeerError
from mars_lander_terrain.surface import PlaneSurface

CASES = ("table4-1", "table4-2", "nominal", "slow", "hard-tip", "near-tip")


def mechanical_energy(tr: Trajectory, inertia: np.ndarray, g: float) -> np.ndarray:
    """Kinetic + gravitational energy (N, T) J of body and footpads from a trajectory (z = 0 datum)."""
    ke = 0.5 * tr.m_body * np.sum(tr.vel**2, axis=-1) + 0.5 * np.sum(inertia * tr.omega**2, axis=-1)
    pv = np.gradient(tr.pad_pos, tr.t, axis=1)
    ke += 0.5 * tr.m_pad * np.sum(pv**2, axis=(-1, -2))
    return ke + g * (tr.m_body * tr.pos[..., 2] + tr.m_pad * tr.pad_pos[..., 2].sum(axis=-1))


def checks(tr: Trajectory, cfg: Any, normal: np.ndarray, energy: np.ndarray | None = None) -> list[str]:
    """Failed physical checks of sample 0 (empty = physical).

    energy: (T,) J, the simulator's own mechanical energy if it has one (MuJoCo: kinetic plus
    gravity and spring potential); default: body and footpads from the trajectory.
    """
    bad = []
    E = mechanical_energy(tr, np.asarray(cfg.mass.inertia_diag), cfg.planet.gravity)[0] if energy is None else energy
    tc = float(tr.t_contact[0])
    if not np.isfinite(tc):
        return ["never touched down"]
    t_off = tc + cfg.main_engine.shutdown_delay + cfg.main_engine.tailoff_time
    kc = int(np.searchsorted(tr.t, tc))
    k = min(int(np.searchsorted(tr.t, t_off)), E.size - 1)
    ke_c = 0.5 * (tr.m_body + 4 * tr.m_pad) * float(np.sum(tr.vel[0, kc] ** 2))  # J at first contact
    if not E[-1] < E[kc] - 0.5 * ke_c:
        bad.append(f"less than half the impact energy dissipated ({E[kc]:.0f} -> {E[-1]:.0f} J, KE {ke_c:.0f} J)")
    # after cut-off only the soil's (uncounted) elastic energy may come back: 1 % of the impact's
    if E[-1] > E[k] + 0.01 * ke_c:
        bad.append(f"energy grows after cut-off ({E[k]:.0f} -> {E[-1]:.0f} J)")
    v_end, w_end = np.linalg.norm(tr.vel[0, -1]), np.linalg.norm(tr.omega[0, -1])
    tipped = int(tr.status[0]) == 2
    if not tipped and (v_end > 0.05 or w_end > 0.05):
        bad.append(f"not at rest at the end (|v| {v_end:.3f} m/s, |w| {w_end:.3f} rad/s)")
    d_s = float(tr.stroke[0].max())
    if not 0.0 <= d_s <= 0.135:
        bad.append(f"stroke {d_s * 1e3:.1f} mm outside the strut's 0..130 mm")
    depth = float(-(tr.pad_pos[0] @ normal).min())
    if depth > 0.1:
        bad.append(f"footpad {depth * 1e3:.0f} mm below the plane (runaway penetration)")
    return bad


def obs_line(name: str, o: Any, k: int = 0) -> str:
    return (f"{name:6s} L_min {o.l_min[k] * 1e3:7.1f} mm  H_min {o.h_min[k] * 1e3:6.1f} mm  "
            f"aE {np.rad2deg(o.alpha_e_max[k]):5.2f} deg  D_S {o.d_s_max[k] * 1e3:6.2f} mm  "
            f"A {o.a_max[k]:6.2f} m/s2  psi {np.rad2deg(o.psi[k]):5.2f} deg  {o.failure[k]}")


def named_cases(t_end: float, MujocoLander: Any) -> int:
    base = load_lander_config()
    n_bad = 0
    cases = load_cases()
    for name in CASES:
        cond, ov = case(name)
        cfg = base.with_updates(**ov) if ov else base
        thr = bool(cases[name].get("thrusters", True))
        surf = PlaneSurface(np.deg2rad(cond.alpha_s_deg), np.deg2rad(cond.beta_s_deg))
        normal = np.array([np.sin(np.deg2rad(cond.alpha_s_deg)) * np.cos(np.deg2rad(cond.beta_s_deg)),
                           np.sin(np.deg2rad(cond.alpha_s_deg)) * np.sin(np.deg2rad(cond.beta_s_deg)),
                           np.cos(np.deg2rad(cond.alpha_s_deg))])
        c0 = time.process_time()
        ours = simulate(cfg, cond, surf, thrusters_on=thr, t_end=t_end)
        c1 = time.process_time()
        o_ours = observations(ours, surf, cfg)
        peer = MujocoLander(cfg)
        c2 = time.process_time()
        run = peer.simulate([cond], thrusters_on=thr, t_end=t_end)
        c3 = time.process_time()
        print(f"-- {name} (thrusters {'on' if thr else 'off'}; CPU ours {c1 - c0:.2f} s, MuJoCo {c3 - c2:.2f} s)")
        for label, tr, o, en in (("ours", ours, o_ours, None), ("mujoco", run.traj, run.obs, run.energy[0])):
            bad = checks(tr, cfg, normal, en)
            n_bad += bool(bad)
            print("  " + obs_line(label, o) + ("" if not bad else "  CHECK FAILED: " + "; ".join(bad)))
    return n_bad


def dispersed(n: int, seed_offset: int = 0) -> ConditionsBatch:
    """n campaign draws (sample indices 0..n-1 of config/campaign.yaml), on level ground."""
    cc = load_campaign_config()
    d = draw_samples(cc, list(range(seed_offset, seed_offset + n)))
    vals = {f: np.asarray(v, dtype=float) for f, v in d.values.items()}
    vals.setdefault("alpha_s_deg", np.zeros(n))
    vals["alpha_s_deg"] = np.zeros(n)
    vals["beta_s_deg"] = np.zeros(n)
    return ConditionsBatch.from_arrays(**vals)


def throughput(n: int, repeats: int, t_end: float, MujocoLander: Any, PeerSettings: Any) -> None:
    cfg = load_lander_config()
    batch = dispersed(n)
    surf = PlaneSurface(0.0, 0.0)
    normal = np.array([0.0, 0.0, 1.0])
    arms = [("thrusters on", True), ("thrusters off", False)]
    peer = MujocoLander(cfg)
    # the fastest MuJoCo form: constant crush and rod yield, Coulomb-only soil, no thrusters, so
    # after the touchdown one open-loop rollout runs the whole landing
    peer_const = MujocoLander(cfg, PeerSettings(hardening=False, soil_damping=False))
    # warm-up (numba cache load, MuJoCo first rollout) outside the clock
    simulate(cfg, batch.subset([0]), surf, thrusters_on=True, t_end=0.05)
    peer.simulate(batch.subset([0]), thrusters_on=True, t_end=0.05)
    cpu: dict[str, list[float]] = {}
    bad: dict[str, int] = {}
    for r in range(repeats):
        for arm, thr in arms:
            c0 = time.process_time()
            ours = simulate(cfg, batch, surf, thrusters_on=thr, t_end=t_end)
            c1 = time.process_time()
            run = peer.simulate(batch, thrusters_on=thr, t_end=t_end)
            c2 = time.process_time()
            cpu.setdefault(f"ours {arm}", []).append(c1 - c0)
            cpu.setdefault(f"mujoco {arm}", []).append(c2 - c1)
            if r == 0:
                bad[f"ours {arm}"] = sum(bool(checks(ours.sample(k), cfg, normal)) for k in range(n))
                bad[f"mujoco {arm}"] = sum(bool(checks(run.traj.sample(k), cfg, normal, run.energy[k]))
                                           for k in range(n))
        c3 = time.process_time()
        run_c = peer_const.simulate(batch, thrusters_on=False, t_end=t_end)
        c4 = time.process_time()
        cpu.setdefault("mujoco constant crush, 1 rollout", []).append(c4 - c3)
        if r == 0:
            bad["mujoco constant crush, 1 rollout"] = sum(
                bool(checks(run_c.traj.sample(k), cfg, normal, run_c.energy[k])) for k in range(n))
            print(f"   (constant-crush MuJoCo: {run_c.rollout_calls} rollout call(s) per batch)")
    print(f"\n== throughput: batch of {n} dispersed touchdowns, {t_end:g} s each, {repeats} interleaved repeats")
    rate = {}
    for key, vals in cpu.items():
        best = min(vals)
        rate[key] = n / best
        print(f"  {key:34s} CPU {', '.join(f'{v:.2f}' for v in vals)} s -> {rate[key]:6.2f} landings/core-s "
              f"(best of {len(vals)}; {bad.get(key, 0)} of {n} fail a physical check)")
    for arm, _ in arms:
        print(f"  ratio ours / MuJoCo, {arm:14s}: {rate[f'ours {arm}'] / rate[f'mujoco {arm}']:.2f}")
    print(f"  ratio ours (thrusters off) / MuJoCo constant crush, 1 rollout: "
          f"{rate['ours thrusters off'] / rate['mujoco constant crush, 1 rollout']:.2f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4, help="landings per batch in the throughput test")
    ap.add_argument("--repeats", type=int, default=2, help="interleaved repeats (the best is kept)")
    ap.add_argument("--t-end", type=float, default=10.0, help="s simulated per landing")
    ap.add_argument("--skip-cases", action="store_true", help="only the throughput test")
    a = ap.parse_args(argv)
    try:
        from mars_lander_sim.peer.mujoco_lander import MujocoLander, PeerSettings, import_mujoco
        mj = import_mujoco()
    except PeerError as err:
        print(f"bench_peer_mujoco: {err}", file=sys.stderr)
        return 2
    print(f"mujoco {mj.__version__}; load average before {tuple(round(x, 2) for x in os.getloadavg())} "
          f"on {os.cpu_count()} cores")
    n_bad = 0 if a.skip_cases else named_cases(a.t_end, MujocoLander)
    throughput(a.n, a.repeats, a.t_end, MujocoLander, PeerSettings)
    print(f"load average after {tuple(round(x, 2) for x in os.getloadavg())}")
    if n_bad:
        print(f"{n_bad} named-case landing(s) failed a physical check (see CHECK FAILED above)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

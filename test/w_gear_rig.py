# ruff: noqa: E702  (short state updates on one line, as in kernel.py)
"""One gear of the lander on a prescribed body, for the sdirk2w return mapping's tests
(test_fine_kick_w.py): the default config's leg 0 (rod hinge, primary bar, two secondary struts,
their laws and tables) with its footpad held by a linear soil spring-damper while the body comes
down at a prescribed velocity (no rotation), so the rod yields and the struts crush; stepped by
sdirk2w's gear rule (`kick.w_gear`, with or without the return mapping) as kernel.advance steps a
gear (half-drift, the laws at the middle of the step from the start-of-step states, the stages,
the correction, the second half-drift), and by explicit (symplectic) Euler at a tiny step as the
reference. SI units: m, s, kg, N, rad; the body frame is the world's, translated."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import fsolve

from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.model.forces import primary_strut, rod_moment, rod_tip, secondary_strut
from mars_lander_sim.core.model.geometry import build_geometry
from mars_lander_sim.core.model.params import SLOT, fill


@dataclass
class Rig:
    """The gear's constants (the kernel's parameter vector and leg 0's geometry) and the drive: the
    body's vertical velocity vb (m/s) until tb, then decelerating linearly to rest at 2 tb (s)."""

    vb: float = -2.0
    tb: float = 1e300
    ks_soil: float = 1e7   # N/m, the soil spring under the footpad (vertical)
    kh_soil: float = 0.0   # N/m, its horizontal stiffness (a footpad dug in: > 0)
    cs_soil: float = 4e3   # N s/m, its damping (each axis)
    c: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        cfg = load_lander_config()
        geo = build_geometry(cfg)
        par = fill(cfg, geo, True, 0.1)
        c: dict[str, Any] = {k: float(par[SLOT[k]]) for k in ("m_pad", "J_rod", "k_primary", "c_primary", "k_strut", "c_strut",
                                              "k_rod", "c_rod", "M_reverse", "strut_xmax", "rod_xmax",
                                              "strut_stop_k", "strut_unload", "rod_unload", "rod_link2")}
        c.update(e_r=geo.e_r, pivot=geo.rod_pivot, A=geo.sec_attach[0].copy(), L0=float(geo.primary_len0[0]),
                 Ls0=geo.sec_len0[0].copy(), rod_tab=geo.rod_moment.y, strut_tab=geo.strut.y, shift_tab=geo.rod_shift.y)
        E, _ = self.tip(c, 0.0)

        def res(x: Any) -> Any:
            return [np.linalg.norm(x - E) - c["L0"], np.linalg.norm(x - c["A"][0]) - c["Ls0"][0],
                    np.linalg.norm(x - c["A"][1]) - c["Ls0"][1]]

        c["p0"] = fsolve(res, E + np.array([0.3, 0.0, -0.9]), xtol=1e-14)
        self.c = c

    @staticmethod
    def tip(c: dict[str, Any], a: float) -> tuple[Any, Any]:
        """The rod tip E (body frame, m) and dE/dalpha (m/rad) at link angle a (rad)."""
        E, dE = rod_tip(a, c["e_r"], c["pivot"], 0, c["rod_link2"], c["shift_tab"], c["rod_xmax"])
        return np.array(E), np.array(dE)

    def body(self, t: float) -> tuple[float, float]:
        """The body's height change (m) and vertical velocity (m/s) at t (s)."""
        vb, tb = self.vb, self.tb
        if t <= tb:
            return vb * t, vb
        if t <= 2 * tb:
            s = t - tb
            return vb * (tb + s - 0.5 * s * s / tb), vb * (1.0 - s / tb)
        return vb * 1.5 * tb, 0.0

    def forces(self, t: float, p: Any, v: Any, a: float, ad: float, alp: float, dmax: Any) -> dict[str, Any]:
        """Every element's force at t (s) for the footpad at p, v (m, m/s) and the link at a, ad (rad,
        rad/s) from the states alp (rad), dmax (2, m), by the kernel's laws."""
        c = self.c
        zb, vzb = self.body(t)
        sh = np.array([0.0, 0.0, zb]); vsh = np.array([0.0, 0.0, vzb])
        E, dE = self.tip(c, a)
        d = p - (E + sh); dv = v - (dE * ad + vsh)
        fp, u0, u1, u2, Ldot = primary_strut(c["k_primary"], c["c_primary"], c["L0"], d[0], d[1], d[2], dv[0], dv[1],
                                             dv[2])
        u = np.array([u0, u1, u2])
        ku_r = c["rod_unload"] * c["k_rod"]; ku_s = c["strut_unload"] * c["k_strut"]
        Mtr, alp_n, krt = rod_moment(a, alp, c["k_rod"], c["M_reverse"], False, c["rod_tab"], c["rod_xmax"], ku_r)
        F = fp * u
        out: dict[str, Any] = {"fp": fp, "u": u, "Ldot": Ldot, "dE": dE, "Mtr": Mtr, "krt": krt, "alp": alp_n,
                               "fs": [], "s": [], "kt": [], "ct": [], "Lsd": [], "D": [], "dmax": []}
        for j in range(2):
            s = p - (c["A"][j] + sh)
            Ls = float(np.linalg.norm(s)); s = s / Ls
            Lsd = float(s @ (v - vsh)); D = c["Ls0"][j] - Ls
            fs, dm, kt, ct = secondary_strut(D, dmax[j], Lsd, 0.0, c["k_strut"], c["c_strut"], False, c["strut_tab"],
                                             c["strut_xmax"], c["strut_stop_k"], ku_s)
            F = F + fs * s
            for k, x in zip(("fs", "s", "kt", "ct", "Lsd", "D", "dmax"), (fs, tuple(s), kt, ct, Lsd, D, dm)):
                out[k].append(x)
        out["F"] = F
        out["jb3"] = -float(u @ dE)
        out["F3"] = fp * out["jb3"] - Mtr - c["c_rod"] * ad
        out["Fs"] = np.array([self.kh_soil, self.kh_soil, self.ks_soil]) * (c["p0"] - p)
        return out

    def start(self) -> dict[str, Any]:
        """The state at t = 0: footpad at rest at its rest point, link at 0, no plastic state."""
        return {"t": 0.0, "p": self.c["p0"].copy(), "v": np.zeros(3), "a": 0.0, "ad": 0.0, "alp": 0.0,
                "dmax": [0.0, 0.0], "W_rod": 0.0, "W_plastic": 0.0}

    def euler(self, T: float, dt: float) -> dict[str, Any]:
        """Symplectic Euler to T (s) at dt (s): velocities with the forces at the start of the step, then
        positions with the new velocities; the states follow the laws at each step. W_rod (J): the work
        into the hinge, sum M da; W_plastic (J): its plastic part, sum M dalpha_p."""
        c = self.c
        x = self.start()
        mp, Jr, cr = c["m_pad"], c["J_rod"], c["c_rod"]
        C = self.cs_soil
        for k in range(int(round(T / dt))):
            f = self.forces(x["t"], x["p"], x["v"], x["a"], x["ad"], x["alp"], x["dmax"])
            Fp = f["F"] + f["Fs"] - C * x["v"]
            v = x["v"] + dt * Fp / mp
            ad = x["ad"] + dt * f["F3"] / Jr
            x["W_plastic"] += f["Mtr"] * (f["alp"] - x["alp"])
            x["W_rod"] += (f["Mtr"] + cr * x["ad"]) * dt * ad
            x.update(p=x["p"] + dt * v, v=v, a=x["a"] + dt * ad, ad=ad, alp=f["alp"], dmax=list(f["dmax"]),
                     t=(k + 1) * dt)
        return x

    def sdirk2w(self, T: float, dt: float, rm: bool = True, check: bool = False) -> dict[str, Any]:
        """kernel.advance's sdirk2w step of this gear to T (s) at dt (s) (the footpad's mid-step velocity
        taken as its start value: every force here is linear in the velocities). rm: the return
        mapping (else the session-10 step: the states taken at the middle of the step). W_rod: the
        kernel's ledger of the hinge, J. check: also the largest relative residual of the momentum
        balance M (Y_2 - y) / dt = the step's mean element forces ("resid"; pad and rod) and the number
        of steps whose velocities the return mapping changed ("n_mapped")."""
        from mars_lander_sim.core.model.kick import w_gear

        c = self.c
        x = self.start()
        mp, Jr, cr, kp, cp = c["m_pad"], c["J_rod"], c["c_rod"], c["k_primary"], c["c_primary"]
        Ccs = np.eye(3) * self.cs_soil
        Sc = (self.kh_soil, 0.0, 0.0, self.kh_soil, 0.0, self.ks_soil)
        rod_c = (c["k_rod"], c["M_reverse"], False, c["rod_xmax"], c["rod_unload"] * c["k_rod"])
        strut_c = (c["k_strut"], c["c_strut"], False, c["strut_xmax"], c["strut_stop_k"], c["strut_unload"] * c["k_strut"])
        h2 = 0.5 * dt
        A4 = np.zeros((4, 4))
        x["resid"] = 0.0; x["n_mapped"] = 0; x["W_damp"] = 0.0
        for k in range(int(round(T / dt))):
            t = k * dt
            pm = x["p"] + h2 * x["v"]; am = x["a"] + h2 * x["ad"]
            f = self.forces(t + h2, pm, x["v"], am, x["ad"], x["alp"], x["dmax"])
            y = (x["v"][0], x["v"][1], x["v"][2], x["ad"])
            jb = (f["u"][0], f["u"][1], f["u"][2], f["jb3"])
            out = w_gear(A4, dt, mp, Jr, jb, kp, cp, f["fp"], f["Ldot"], tuple(f["s"]), tuple(f["fs"]), tuple(f["kt"]),
                         tuple(f["ct"]), tuple(f["Lsd"]), Sc, Ccs, tuple(f["Fs"]), f["krt"], cr, f["Mtr"], f["F"][0],
                         f["F"][1], f["F"][2], f["F3"], y, y[:3], (rm, am, tuple(f["D"]), x["alp"], tuple(x["dmax"]),
                         rod_c, strut_c, (0.0, 0.0)), c["rod_tab"], c["strut_tab"])
            vn = np.array(out[:3]); adn = out[3]
            if check:
                pad = out[8] * f["u"] + out[9] * np.array(f["s"][0]) + out[10] * np.array(f["s"][1]) + np.array(out[11:14])
                r_pad = np.abs(mp * (vn - x["v"]) / dt - pad).max() / max(np.abs(pad).max(), 1.0)
                rod = out[8] * f["jb3"] - out[14]
                r_rod = abs(Jr * (adn - x["ad"]) / dt - rod) / max(abs(rod), 1.0)
                x["resid"] = max(x["resid"], r_pad, r_rod)
                o2 = w_gear(A4, dt, mp, Jr, jb, kp, cp, f["fp"], f["Ldot"], tuple(f["s"]), tuple(f["fs"]), tuple(f["kt"]),
                            tuple(f["ct"]), tuple(f["Lsd"]), Sc, Ccs, tuple(f["Fs"]), f["krt"], cr, f["Mtr"], f["F"][0],
                            f["F"][1], f["F"][2], f["F3"], y, y[:3], (False, am, tuple(f["D"]), x["alp"],
                            tuple(x["dmax"]), rod_c, strut_c, (0.0, 0.0)), c["rod_tab"], c["strut_tab"])
                x["n_mapped"] += int(np.abs(np.array(o2[:4]) - np.array(out[:4])).max() > 1e-9)
            x["W_rod"] += dt * out[14] * 0.5 * (x["ad"] + adn)
            x["W_damp"] += dt * cr * (0.5 * (x["ad"] + adn)) ** 2
            alp_n = out[15] if rm else f["alp"]
            x["W_plastic"] += (out[14] - cr * 0.5 * (x["ad"] + adn)) * (alp_n - x["alp"])
            x.update(p=pm + np.array(out[4:7]) + h2 * vn, a=am + out[7] + h2 * adn, v=vn, ad=adn, alp=alp_n,
                     dmax=[out[16], out[17]] if rm else list(f["dmax"]), t=(k + 1) * dt)
        return x

    def elastic_energy(self, x: dict[str, Any]) -> float:
        """The hinge's stored elastic energy (J) in state x: M^2 / (2 k_u)."""
        c = self.c
        M = rod_moment(x["a"], x["alp"], c["k_rod"], c["M_reverse"], False, c["rod_tab"], c["rod_xmax"],
                       c["rod_unload"] * c["k_rod"])[0]
        return M * M / (2.0 * c["rod_unload"] * c["k_rod"])


def state_error(x: dict[str, Any], ref: dict[str, Any]) -> dict[str, float]:
    """Deviations of a state from the reference: footpad position (m), link angle and plastic angle
    (rad), the struts' crush (m)."""
    return {"p": float(np.abs(x["p"] - ref["p"]).max()), "a": abs(x["a"] - ref["a"]),
            "alp": abs(x["alp"] - ref["alp"]), "dmax": float(np.abs(np.array(x["dmax"]) - np.array(ref["dmax"])).max())}


__all__ = ["Rig", "state_error"]

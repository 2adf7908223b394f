"""Session 20's in-contact step (docs/performance.md, "The in-contact step, session 20 (step20)").

The kernel's footpad disc is `forces.disc_forces`: the table of delta^eps indexed in place (no
`soil_normal` call with array arguments per point) and the tangent stiffness only when a stiff gear
reads it (opts[2], need_s); the rod tip from scalars (`rod_tip_at`, the shift table looked up by the
caller). These tests pin each against its reference form on real footpad patches (the stepper's, on
the default campaign terrain) with pads partly and fully on the ground. Functions called from
Python are compiled one by one, so fused multiply-adds may differ from the inlined kernel's: the
rod tip is compared to rounding, the disc outputs bit for bit (one compiled body, two flags).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mars_lander_sim.core.model import forces as F


def _stepper() -> Any:
    from mars_lander_sim.campaign.config import load_campaign_config
    from mars_lander_sim.campaign.engine import build_terrain, load_lander
    from mars_lander_sim.campaign.seeds import draw_samples
    from mars_lander_sim.campaign.table import CONDITION_FIELDS
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_sim.core.stepper import Stepper

    cfg = load_campaign_config(None, samples=1, workers=1)
    d = draw_samples(cfg, [0])
    cb = ConditionsBatch(**{f: np.asarray(d.values[f], dtype=float) for f in CONDITION_FIELDS})
    surface = build_terrain(cfg)
    st = Stepper(load_lander(cfg), cb, surface, d.site_xy)
    return st, surface


@pytest.fixture(scope="module")
def cases() -> list[dict[str, Any]]:
    """Discs of the four pads at 10 depths from 8 mm above the ground to 6 mm in it, tilted by up to
    0.02 rad, moving at random (m, m/s): clear, partly and fully touching discs."""
    st, surface = _stepper()
    rng = np.random.default_rng(20)
    out = []
    for depth in np.linspace(-0.008, 0.006, 10):
        for i in range(4):
            px, py = float(st.p[0, i, 0]), float(st.p[0, i, 1])
            h = float(np.asarray(surface.height(np.array([px]), np.array([py])))[0])
            t1, t2 = rng.uniform(-0.02, 0.02, 2)
            a = np.array([math.cos(t1), 0.0, math.sin(t1)])
            b = np.array([0.0, math.cos(t2), math.sin(t2)])
            out.append({"st": st, "i": i, "p": (px, py, h - depth), "a": tuple(a), "b": tuple(b),
                        "v": tuple(rng.normal(0.0, 0.5, 3))})
    return out


def _disc(c: dict[str, Any], fn: Any, opts: Any = None) -> tuple[Any, ...]:
    st = c["st"]
    C = np.zeros((3, 3))
    sf = np.zeros(2, dtype=np.int64)
    pts = np.zeros((st.geo.disc_offsets.shape[0], 7))
    disc_r = float(np.max(np.hypot(st.geo.disc_offsets[:, 0], st.geo.disc_offsets[:, 1])))
    args = (st.par, st.pow_tab, np.ascontiguousarray(st.geo.disc_offsets), np.ascontiguousarray(st.geo.disc_weights),
            st.H, st.GX, st.GY, st.Hb, st.org, 0, c["i"], float(st.res), disc_r, *c["p"], *c["a"], *c["b"], *c["v"], C, sf)
    if opts is None:
        res = fn(*args, False, pts, True)
    else:
        res = fn(*args, pts, opts)
    return res, C.copy(), sf.copy()


def test_disc_forces_without_stiffness_is_contact_disc_but_the_stiffness(cases: list[dict[str, Any]]) -> None:
    touching = 0
    for c in cases:
        (f0, f1, f2, S, g, va, nl), C, sf = _disc(c, F.contact_disc)
        (e0, e1, e2, Se, ge, vae, nle), Ce, sfe = _disc(c, F.disc_forces, (False, True, False))
        assert (e0, e1, e2, ge, vae, nle) == (f0, f1, f2, g, va, nl)
        assert np.array_equal(C, Ce) and np.array_equal(sf, sfe)
        assert Se == (0.0,) * 6
        touching += nl > 0
        if nl > 0:
            assert S[5] > 0.0  # the stiffness is there when asked for (its normal-normal entry)
    assert 10 < touching < len(cases)  # some discs clear, most touching


def test_disc_force_is_eq2_with_soil_normal_per_point(cases: list[dict[str, Any]]) -> None:
    """The in-place table lookup against `soil_normal` (the law's reference form): the elastic force
    sum_m w_m K delta_m^eps n_m from the stored loaded points, to rounding."""
    n_loaded = 0
    for c in cases:
        (f0, f1, f2, _S, _g, _va, nl), _C, _sf = _disc(c, F.contact_disc)
        st = c["st"]
        pts = np.zeros((st.geo.disc_offsets.shape[0], 7))
        # the stored points (normal, fk, cn, w, delta) of the same call
        C = np.zeros((3, 3))
        sf = np.zeros(2, dtype=np.int64)
        disc_r = float(np.max(np.hypot(st.geo.disc_offsets[:, 0], st.geo.disc_offsets[:, 1])))
        disc: Any = F.contact_disc
        disc(st.par, st.pow_tab, np.ascontiguousarray(st.geo.disc_offsets),
             np.ascontiguousarray(st.geo.disc_weights), st.H, st.GX, st.GY, st.Hb, st.org, 0, c["i"],
             float(st.res), disc_r, *c["p"], *c["a"], *c["b"], *c["v"], C, sf, False, pts, True)
        ref = np.zeros(3)
        for m in range(nl):
            dpow, _s = F.soil_normal(st.par, st.pow_tab, st.par[F.P_EPS], st.par[F.P_POW_TABLE] > 0.5, pts[m, 6])
            fk = pts[m, 5] * st.par[F.P_K] * dpow
            assert fk == pytest.approx(pts[m, 3], rel=1e-13)
            ref += fk * pts[m, :3]
        n_loaded += nl
        assert np.allclose([f0, f1, f2], ref, rtol=1e-12, atol=1e-9)
    assert n_loaded > 100


def test_soil_ramp_is_the_smoothstep() -> None:
    ramp = 1e-3
    for d in (1e-5, 2e-4, 5e-4, 9.99e-4, 1e-3, 0.02):
        sr = min(d / ramp, 1.0)
        assert F.soil_ramp(ramp, d) == pytest.approx(sr * sr * (3.0 - 2.0 * sr), rel=1e-15)
    assert F.soil_ramp(ramp, 2e-3) == 1.0


def test_rod_tip_at_is_rod_tip() -> None:
    st, _surface = _stepper()
    g = st.geo
    tab = np.ascontiguousarray(g.rod_shift.y)  # the kernel's shift table (Stepper._kernel)
    xmax = float(st.par[F.P_ROD_XMAX])
    L2 = float(st.par[F.P_L2])
    for a in np.linspace(-0.05, xmax + 0.05, 37):
        for i in range(4):
            E, dE = F.rod_tip(float(a), g.e_r, g.rod_pivot, i, L2, tab, xmax)
            S = F._table(tab, xmax, float(a))
            dS = (F._table(tab, xmax, float(a) + 1e-5) - S) / 1e-5
            E2, dE2 = F.rod_tip_at(float(a), g.e_r[i, 0], g.e_r[i, 1], g.rod_pivot[i, 0], g.rod_pivot[i, 1],
                                   g.rod_pivot[i, 2], L2, S, dS)
            # compiled apart (fused multiply-adds across S differ): equal to rounding
            assert np.allclose(E, E2, rtol=1e-14, atol=1e-15) and np.allclose(dE, dE2, rtol=1e-9, atol=1e-10)  # dS: a 1e-5 difference
    with pytest.raises(AssertionError, match="differ"):  # the comparison can fail: a shifted table
        E, _ = F.rod_tip(0.1, g.e_r, g.rod_pivot, 0, L2, tab, xmax)
        E2, _ = F.rod_tip_at(0.1, g.e_r[0, 0], g.e_r[0, 1], g.rod_pivot[0, 0], g.rod_pivot[0, 1], g.rod_pivot[0, 2],
                             L2, F._table(tab, xmax, 0.1) + 1e-6, 0.0)
        assert np.allclose(E, E2, rtol=1e-14, atol=1e-15), "rod tips differ"

"""scripts/bench_lanes.py: the lanes-of-samples disc gives contact_disc's forces (to rounding).

Snapshots are built from the real footpad patches of two default-campaign samples (the stepper's
initial patches on the campaign terrain), each pad moved to the ground at its centre plus a gap of
-6..+4 mm, tilted and moving at random, so some discs are clear (culled), some partly and some
fully on the ground; the equality check of the benchmark then runs on them.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import bench_lanes as B  # noqa: E402


def _snapshots(seed: int = 80, per_pad: int = 4) -> dict[str, Any]:
    from mars_lander_sim.campaign.config import load_campaign_config
    from mars_lander_sim.campaign.engine import build_terrain, load_lander
    from mars_lander_sim.campaign.seeds import draw_samples
    from mars_lander_sim.campaign.table import CONDITION_FIELDS
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_sim.core.stepper import Stepper

    cfg = load_campaign_config(None, samples=2, workers=1)
    d = draw_samples(cfg, [0, 1])
    cb = ConditionsBatch(**{f: np.asarray(d.values[f], dtype=float) for f in CONDITION_FIELDS})
    surface = build_terrain(cfg)
    st = Stepper(load_lander(cfg), cb, surface, d.site_xy)
    rng = np.random.default_rng(seed)
    g = st.geo
    rows: list[Any] = []
    keys: list[Any] = []
    grids: dict[str, list[Any]] = {k: [] for k in ("H", "GX", "GY", "Hb", "org")}
    buf = np.zeros((4, 12))
    for n in range(st.n):
        for rep in range(per_pad):
            q = st.q[n] + rng.normal(0.0, 0.03, 4)  # a tilted body: tilted pads
            q /= np.linalg.norm(q)
            p = st.p[n].copy()
            h = np.asarray(surface.height(p[:, 0], p[:, 1]), dtype=float)
            p[:, 2] = h + rng.uniform(-0.006, 0.004, 4)
            pv = rng.normal(0.0, 0.5, (4, 3))
            B._pad_axes(st.par, g.rod_shift.y, g.e_r, g.rod_pivot, q, st.r[n], p, pv, st.al[n], buf)
            for i in range(4):
                rows.append(buf[i].copy())
                keys.append((0, i, rep, n))
                for k in grids:
                    grids[k].append(getattr(st, k)[n, i].copy())
    snap: dict[str, Any] = {k: np.ascontiguousarray(np.array(v)[:, None]) for k, v in grids.items()}
    snap.update(X=np.array(rows), keys=np.array(keys, dtype=np.int64), par=st.par.copy(), pow_tab=st.pow_tab,
                disc_off=np.ascontiguousarray(g.disc_offsets), disc_w=np.ascontiguousarray(g.disc_weights),
                res=np.float64(st.res))
    return snap


@pytest.fixture(scope="module")
def snap() -> dict[str, Any]:
    return _snapshots()


def test_lanes_match_contact_disc_on_clear_partial_and_touching_pads(snap: dict[str, Any]) -> None:
    b = B.Bench(snap, lanes=(4,), noalias=(False, True))
    _, fl = b.forms["scalar"](1)
    assert 0 < fl[:, 1].sum() < b.M  # both on and off the ground
    out, _ = b.forms["scalar"](1)
    assert np.any(out[:, 2] > 0.0)  # real vertical soil forces
    dev = b.check()
    assert set(dev) == {"scalar", "lanes-4", "lanes-4-na"}
    assert max(dev.values()) < 1e-9


def test_check_catches_a_wrong_lane_result(snap: dict[str, Any]) -> None:
    b = B.Bench(snap, lanes=(4,), noalias=(False,))
    right = b.forms["lanes-4"]

    def wrong(reps: int) -> tuple[Any, Any]:
        out, fl = right(reps)
        out[:, 2] *= 1.0 + 1e-6  # a vertical force off by 1 ppm
        return out, fl

    b.forms["lanes-4"] = wrong
    with pytest.raises(AssertionError, match="lanes-4: deviates from contact_disc"):
        b.check()

"""The campaign's overheads outside the step (issue 13, session 5): each shortcut gives the numbers
of the code it stands in front of, bit for bit.

- the terrain index's compiled pairs (mars_lander_terrain.index_kernels) = the numpy pairs, and
  the heights and normals built on them;
- the stepper's patch gate (core.patch_gate) answers "all well inside" only when the exact
  re-centring test would re-centre nothing;
- the shrinking tail of batches (runner.batch_sizes) covers every sample once;
- a forkserver-started campaign gives the table of an in-process one (and of spawned workers,
  test_campaign_runner.py), and accounts for its workers' CPU.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from mars_lander_sim.campaign import runner
from mars_lander_sim.campaign.config import load_campaign_config
from mars_lander_sim.campaign.engine import build_terrain
from mars_lander_sim.campaign.runner import batch_sizes, run_campaign
from mars_lander_sim.core import patch_gate
from mars_lander_sim.core.conditions import ConditionsBatch
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.model import kernel as K
from mars_lander_sim.core.stepper import (NOZZLE_PATCH_HALF, NOZZLE_PATCH_MARGIN, PATCH_HALF, PATCH_MARGIN,
                                          Stepper)
from mars_lander_sim.campaign.table import CONDITION_FIELDS


@pytest.fixture(scope="module")
def field():
    return build_terrain(load_campaign_config(None, samples=4))


def _numpy_touching(surface, x, y):
    pt, feat = surface._index.pairs(x, y)
    dx = x[pt] - surface._fx[feat]
    dy = y[pt] - surface._fy[feat]
    r2 = dx * dx + dy * dy
    keep = np.flatnonzero(r2 < surface._r2[feat])
    return pt[keep], feat[keep], dx[keep], dy[keep], r2[keep]


def test_compiled_terrain_pairs_equal_the_numpy_pairs(field, monkeypatch: pytest.MonkeyPatch) -> None:
    import numba  # noqa: F401 - the compiled path is taken when numba is imported

    rng = np.random.default_rng(7)
    x = rng.uniform(-3.0, 53.0, 50_000)
    y = rng.uniform(-3.0, 53.0, 50_000)
    x[:3] = [np.nan, np.inf, -1e9]
    got = field._touching(x, y)
    want = _numpy_touching(field, x, y)
    assert len(want[0]) > 1000
    for g, w in zip(got, want):
        assert g.dtype == w.dtype and np.array_equal(g, w)
    # heights and normals of a footpad patch grid, both paths
    gx, gy = np.meshgrid(20.0 + 0.0125 * np.arange(49), 30.0 + 0.0125 * np.arange(49))
    h1, n1 = field.height_normal(gx, gy)
    monkeypatch.delitem(sys.modules, "numba")
    h2, n2 = field.height_normal(gx, gy)
    assert np.array_equal(h1, h2) and np.array_equal(n1, n2)


def _stepper(field, n: int = 6) -> Stepper:
    cfg = load_lander_config()
    rng = np.random.default_rng(3)
    cond = ConditionsBatch(**{f: rng.normal(0.0, 1.0, n) if f != "v_x" else np.full(n, 1.5)
                              for f in CONDITION_FIELDS})
    return Stepper(cfg, cond, field, rng.uniform(10.0, 40.0, (n, 2)), thrusters_on=False, t_end=0.2)


def _gate(st: Stepper) -> bool:
    return bool(patch_gate.all_well_inside(st.p, st.org, PATCH_HALF, PATCH_HALF - PATCH_MARGIN, st.status,
                                           K.ST_RUNNING, True, st.r, st.q, st.geo.nozzle, st.orgn,
                                           NOZZLE_PATCH_HALF, NOZZLE_PATCH_HALF - NOZZLE_PATCH_MARGIN))


def test_patch_gate_says_inside_only_when_nothing_is_re_centred(field) -> None:
    st = _stepper(field)
    assert _gate(st)  # at the start every footpad and the nozzle sit at their patch centres
    lim = PATCH_HALF - PATCH_MARGIN
    for shift, axis, inside, moves in ((lim - 1e-6, 0, True, False), (lim - 1e-11, 1, False, False),
                                       (lim + 1e-6, 0, False, True)):
        s2 = _stepper(field)
        s2.p[2, 1, axis] += shift
        assert _gate(s2) == inside  # inside the band: skipped; within it or beyond: the exact test
        before = s2.patch_refreshes
        s2._refresh_patches()
        assert (s2.patch_refreshes > before) == moves
    s4 = _stepper(field)
    s4.r[1, 0] += NOZZLE_PATCH_HALF - NOZZLE_PATCH_MARGIN + 1e-3  # the nozzle near its patch edge
    assert not _gate(s4)
    s4.status[1] = K.ST_TIPPED  # a stopped sample is not re-centred
    assert _gate(s4)


def test_shrinking_tail_covers_every_sample_once() -> None:
    for n, size, w in ((1500, 50, 2), (100, 50, 2), (7, 50, 4), (1500, 50, 1), (0, 50, 2), (301, 13, 3), (12, 2, 2)):
        b = batch_sizes(n, size, w)
        assert sum(b) == n and all(1 <= k <= size for k in b)
        if w == 1 or size < 10:
            assert b == [size] * (n // size) + ([n % size] if n % size else [])
    b = batch_sizes(1500, 50, 2)
    assert b[0] == 50 and b[-1] < 50 and min(b) >= 10


def test_forkserver_campaign_equals_in_process_and_counts_worker_cpu(tmp_path: Path) -> None:
    if runner.start_method() != "forkserver":
        pytest.skip("no forkserver on this platform")
    kw = {"samples": 6, "t_end_s": 1.0, "batch_size": 4}
    one = run_campaign(load_campaign_config(None, workers=1, **kw), tmp_path / "one", progress=False)
    two = run_campaign(load_campaign_config(None, workers=2, **kw), tmp_path / "two", progress=False)
    assert two.table.equals(one.table)
    assert pq.read_table(tmp_path / "two" / "results.parquet").equals(pq.read_table(tmp_path / "one" / "results.parquet"))
    assert two.detached_cpu_s > 0.5  # the workers ran 12 landings of 1 s, not counted by RUSAGE_CHILDREN
    assert two.worker_max_rss_mb > 50.0
    assert one.detached_cpu_s == 0.0

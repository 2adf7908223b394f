"""bags/: the example bags are reproducible by scripts/make_bags.py (compared by value)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from mars_lander_sim.ros import bag_eval, bagio, graphmsgs

REPO = Path(__file__).resolve().parents[1]


def _make_bags_module():
    spec = importlib.util.spec_from_file_location("make_bags", REPO / "scripts" / "make_bags.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


def _values(path: Path) -> list[tuple[str, int, object]]:
    return [(t, ns, graphmsgs.to_plain(m)) for t, ns, m in bagio.read_messages(path)]


def _close(a: object, b: object) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return bool(np.isclose(a, b, rtol=1e-9, atol=1e-12))
    return a == b


def test_rebuilt_example_bag_equals_committed_one(tmp_path: Path) -> None:
    committed = REPO / "bags" / "nominal"
    assert (committed / "metadata.yaml").is_file(), "run: python scripts/make_bags.py"
    rebuilt = _make_bags_module().make_bag("nominal", tmp_path)
    a, b = _values(committed), _values(rebuilt)
    assert [(t, ns) for t, ns, _ in a] == [(t, ns) for t, ns, _ in b]
    bad = [(t, ns) for (t, ns, x), (_, _, y) in zip(a, b) if not _close(x, y)]
    assert not bad, f"{len(bad)} messages differ, first {bad[:3]} (model changed? re-run make_bags)"
    with bagio.BagReader(committed) as r1, bagio.BagReader(rebuilt) as r2:
        assert r1.custom_data == r2.custom_data


def test_example_bag_evaluates_like_the_in_process_run() -> None:
    from mars_lander_sim.core.criteria import observations
    from mars_lander_sim.ros.graph import resolve_landing
    from mars_lander_sim.core.simulate import simulate

    mod = _make_bags_module()
    case, t_end, extra = mod.EXAMPLES["near-tip"]
    lg = resolve_landing(case, overrides={**mod.SMALL, **extra}, t_end=t_end)
    traj = simulate(lg.cfg, lg.conditions, lg.plane(), np.array([lg.site]),
                    thrusters_on=lg.thrusters_on, t_end=lg.t_end)
    want = observations(traj, lg.plane(), lg.cfg).as_records()[0]
    got = bag_eval.evaluate_bag(REPO / "bags" / "near-tip").as_records()[0]
    for key in ("l_min", "h_min", "alpha_e_max", "d_s_max", "a_max", "psi"):
        assert got[key] == pytest.approx(want[key], rel=1e-9), key
    assert got["failure"] == want["failure"]

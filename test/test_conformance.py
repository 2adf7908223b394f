"""Pure tests of the conformance checker's judging (mars_lander_gnc.conformance), no ROS."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mars_lander_gnc import conformance as cf
from mars_lander_gnc.errors import ConformanceError
from mars_lander_gnc.law import PaperAttitudeLaw, load_gnc_config
from mars_lander_gnc.runtime import ThrusterWindow
from mars_lander_sim.common import frames

GAINS = load_gnc_config()


def _by_name(name: str) -> cf.Scenario:
    return next(s for s in cf.build_scenarios() if s.name == name)


def _play(sc: cf.Scenario, respond, latency: float = 0.001) -> list[cf.StepResult]:  # type: ignore[no-untyped-def]
    """Answer each step with `respond(step, k) -> (stamp_ns, thrust)` or None (silent)."""
    out = []
    for k, st in enumerate(sc.steps):
        res = cf.StepResult(st)
        r = respond(st, k)
        if r is not None:
            res.replies.append(cf.Reply(r[0], k, tuple(r[1]), latency))
        out.append(res)
    return out


def _paper(sc: cf.Scenario, sign: float = 1.0):  # type: ignore[no-untyped-def]
    """An in-process paper GNC following the ICD (window from the step's events); sign -1 = broken."""
    law = PaperAttitudeLaw(GAINS)
    win = ThrusterWindow(GAINS.window_s)

    def respond(st: cf.Step, k: int):  # type: ignore[no-untyped-def]
        for code, t in st.events:
            win.on_event(code, t)
        q = np.array(st.quat)
        if not np.isfinite(q).all():
            return st.t_ns, np.zeros(10)
        att = frames.control_angles_from_quat(q)[None]
        rates = frames.control_rates_from_body(np.array(st.omega))[None]
        return st.t_ns, law(0.0, sign * att, sign * rates, [win.active(st.t_ns)])[0]

    return respond


def test_scenarios_cover_every_axis_sign_and_window() -> None:
    scs = cf.build_scenarios()
    names = {s.name for s in scs}
    assert {f"{k}_{a}{s}" for k in ("attitude", "rate") for a in "XYZ" for s in "+-"} <= names
    assert {"idle", "malformed", "window"} <= names
    win = _by_name("window")
    act = [st.active for st in win.steps]
    assert sum(act) == 200 and not act[0] and not act[-1]  # 2 s at 100 Hz
    assert any(code == 4 for st in win.steps for code, _ in st.events)
    assert len(cf.build_scenarios(full_window=False)) == len(scs) - 1


@pytest.mark.parametrize("name", [s.name for s in cf.build_scenarios()])
def test_an_icd_conforming_gnc_passes_every_scenario(name: str) -> None:
    sc = _by_name(name)
    assert cf.judge(sc, _play(sc, _paper(sc)), GAINS, late_s=0.1) == []


@pytest.mark.parametrize("name", ["attitude_X+", "attitude_Y-", "rate_Z+", "rate_X-"])
def test_wrong_sign_is_named(name: str) -> None:
    sc = _by_name(name)
    v = cf.judge(sc, _play(sc, _paper(sc, sign=-1.0)), GAINS, late_s=0.1)
    kinds = {x.kind for x in v}
    what = "rate" if name.startswith("rate") else "attitude error"
    assert kinds == {f"wrong sign of response to a known {what}"}, v


def test_each_reply_violation_kind() -> None:
    sc = _by_name("attitude_Y+")
    n_pre = sum(not st.active for st in sc.steps)

    def bad(st: cf.Step, k: int):  # type: ignore[no-untyped-def]
        f = np.zeros(10)
        f[2:4] = 10.0  # B1, B2: restoring for +theta_Y
        if k == 0:
            return st.t_ns, f  # thrust before the window
        if k == n_pre + 1:
            return st.t_ns + 1, f  # wrong stamp
        if k == n_pre + 2:
            return None  # no reply
        if k == n_pre + 3:
            f[0] = math.nan
        if k == n_pre + 4:
            f[6] = -1.0
        if k == n_pre + 5:
            f[2] = 250.0
        return st.t_ns, f

    v = cf.judge(sc, _play(sc, bad), GAINS, late_s=0.1)
    kinds = [x.kind for x in v]
    for kind in ("thrust outside the window", "wrong stamp", "no reply", "NaN thrust",
                 "negative thrust", "over-limit thrust"):
        assert kind in kinds, kinds
    assert "wrong sign of response to a known attitude error" not in kinds
    late = cf.judge(sc, _play(sc, _paper(sc), latency=0.5), GAINS, late_s=0.1)
    assert {x.kind for x in late} == {"late reply"}
    assert "after 500.0 ms (limit 100 ms)" in late[0].detail


def test_silent_gnc_is_no_reply_and_zero_thrust_is_no_response() -> None:
    sc = _by_name("rate_Y-")
    v = cf.judge(sc, _play(sc, lambda st, k: None), GAINS, late_s=0.1)
    assert {x.kind for x in v} == {"no reply"}
    v = cf.judge(sc, _play(sc, lambda st, k: (st.t_ns, np.zeros(10))), GAINS, late_s=0.1)
    assert [x.kind for x in v] == ["no response to a known rate"]


def test_sequence_and_report() -> None:
    rs = [cf.Reply(0, 0, (0.0,) * 10, 0.001), cf.Reply(1, 1, (0.0,) * 10, 0.002), cf.Reply(2, 5, (0.0,) * 10, 0.003)]
    v = cf.check_sequence(rs)
    assert len(v) == 1 and v[0].kind == "sequence not incremented" and "sequence 1 then 5" in v[0].detail
    sc = _by_name("attitude_Z-")
    results = {sc.name: _play(sc, _paper(sc, sign=-1.0))}
    viol = cf.judge(sc, results[sc.name], GAINS, 0.1)
    text = cf.report("broken", [sc], results, viol)
    assert text.startswith("FAIL broken: 1 scenarios, 30 Imu, 30 replies")
    assert "wrong sign of response to a known attitude error x1" in text
    assert cf.report("good", [sc], {sc.name: _play(sc, _paper(sc))}, []).startswith("PASS good")


def test_resolve_command_and_domain(tmp_path: Path) -> None:
    with pytest.raises(ConformanceError, match="GNC executable 'no_such_gnc_xyz' not found"):
        cf.resolve_command("no_such_gnc_xyz", [])
    script = tmp_path / "g.py"
    script.write_text("")
    cmd = cf.resolve_command(str(script), ["--x"])
    assert cmd[1:] == [str(script), "--x"] and "python" in Path(cmd[0]).name
    with pytest.raises(ConformanceError, match="ROS domain id 300 out of 0..232"):
        cf.pick_domain(300)
    assert 101 <= cf.pick_domain(None) <= 200

"""Fast tests of the sim-versus-real tool: profiles, bags, CSV, alignment, location, STLSQ,
plug-ins, error paths. The blind end-to-end runs are in test_diagnose_slow.py."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from mars_lander_sim.diagnose import align as al
from mars_lander_sim.diagnose.candidates import BUILTIN_CANDIDATES, candidate_library
from mars_lander_sim.diagnose.csv_import import csv_columns, import_csv
from mars_lander_sim.diagnose.locate import locate
from mars_lander_sim.core.extensions.plugins import SimContext, load_term
from mars_lander_sim.diagnose.profiles import DROP_RIG, FLIGHT, profile_from_topics
from mars_lander_sim.diagnose.recording import ChannelData, Recording, read_bag, write_bag
from mars_lander_sim.diagnose.sparse import stlsq
from mars_lander_sim.diagnose.truth import ALL_TRUTH
from mars_lander_sim.common.errors import BagError, DiagnoseError

SETUP = {"profile": "drop_rig", "lander": {"main_body_kg": 876.0, "footpad_spacing_m": 2.23},
         "terrain": {"alpha_s_deg": 0.0, "beta_s_deg": 0.0}, "environment": {"gravity": 9.81, "engine": False},
         "planned_conditions": {"v_x": 2.9, "v_h": 1.0, "beta_v_deg": 0.0, "theta_x_deg": 45.0}}


def _recording(n: int = 60, channels: tuple[str, ...] = ("pose", "strokes", "accel")) -> Recording:
    rng = np.random.default_rng(1)
    rec = Recording(profile=DROP_RIG, setup=dict(SETUP))
    t = 100.0 + np.arange(n) * 1e-3
    if "pose" in channels:
        rec.channels["pose"] = ChannelData(t=t[::2].copy(), raw={
            "pos": rng.normal(size=(len(t[::2]), 3)), "quat": np.tile([0.0, 0.0, 0.3826834, 0.9238795], (len(t[::2]), 1))})
    if "strokes" in channels:
        rec.channels["strokes"] = ChannelData(t=t.copy(), raw={"stroke": rng.normal(size=(n, 8)) * 1e-3})
    if "accel" in channels:
        rec.channels["accel"] = ChannelData(t=t.copy(), raw={"f": rng.normal(size=(n, 3))})
    return rec


def test_profiles_have_the_rig_and_flight_channels() -> None:
    assert {c.msgtype for c in DROP_RIG.channels.values()} == {
        "geometry_msgs/msg/PoseStamped", "mars_lander_msgs/msg/StrutStrokes", "sensor_msgs/msg/Imu"}
    assert DROP_RIG.channels["pose"].rate_hz == 500.0 and DROP_RIG.channels["strokes"].rate_hz == 1000.0
    assert set(FLIGHT.channels) == {"imu", "touchdown"}
    assert profile_from_topics({"/rig/pose": "geometry_msgs/msg/PoseStamped"}) is DROP_RIG
    with pytest.raises(DiagnoseError, match="follows no recording profile"):
        profile_from_topics({"/elsewhere": "std_msgs/msg/String"})


def test_bag_round_trip_keeps_values_and_stamps(tmp_path) -> None:
    rec = _recording()
    write_bag(rec, tmp_path / "b")
    back = read_bag(tmp_path / "b")
    assert back.profile is DROP_RIG and back.setup["lander"]["main_body_kg"] == 876.0
    for name, data in rec.channels.items():
        np.testing.assert_allclose(back.channels[name].t, data.t, atol=1e-9)
        for key, arr in data.raw.items():
            np.testing.assert_allclose(back.channels[name].raw[key], arr, atol=1e-12)
    with pytest.raises(BagError, match="exists already"):
        write_bag(rec, tmp_path / "b")


def test_reader_takes_whichever_channels_a_bag_has(tmp_path) -> None:
    write_bag(_recording(channels=("strokes",)), tmp_path / "s")
    assert set(read_bag(tmp_path / "s").channels) == {"strokes"}


def test_malformed_truncated_and_empty_bags_get_one_clear_message(tmp_path) -> None:
    with pytest.raises(BagError, match="bag not found"):
        read_bag(tmp_path / "nothing")
    write_bag(_recording(), tmp_path / "b")
    mcap = next((tmp_path / "b").glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match="truncated"):
        read_bag(tmp_path / "b")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "metadata.yaml").write_text("x: 1\n")
    (tmp_path / "junk" / "a.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        read_bag(tmp_path / "junk")


def test_missing_channels_are_named(tmp_path) -> None:
    rec = Recording(profile=DROP_RIG, setup=dict(SETUP))
    write_bag(rec, tmp_path / "e")
    with pytest.raises(DiagnoseError, match="none of the channels of profile drop_rig"):
        read_bag(tmp_path / "e")


def test_csv_import_builds_the_same_bag(tmp_path) -> None:
    rec = _recording()
    cols = csv_columns(DROP_RIG)
    head = ["t"] + [c for name in ("pose", "strokes", "accel") for c in cols[name]]
    times = sorted({float(t) for c in rec.channels.values() for t in c.t})
    lines = [",".join(head)]
    for t in times:
        row = [f"{t:.9f}"]
        for name in ("pose", "strokes", "accel"):
            d = rec.channels[name]
            i = np.flatnonzero(np.isclose(d.t, t, rtol=0.0, atol=1e-12))
            vals = np.concatenate([d.raw[k][i[0]] for k in d.raw]) if i.size else [None] * len(cols[name])
            row += ["" if v is None else repr(float(v)) for v in vals]
        lines.append(",".join(row))
    (tmp_path / "in.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "setup.yaml").write_text(yaml.safe_dump(SETUP))
    import_csv(tmp_path / "in.csv", tmp_path / "bag", "drop_rig", tmp_path / "setup.yaml")
    back = read_bag(tmp_path / "bag")
    np.testing.assert_allclose(back.channels["accel"].raw["f"], rec.channels["accel"].raw["f"])
    np.testing.assert_allclose(back.channels["pose"].t, rec.channels["pose"].t, atol=1e-9)
    (tmp_path / "bad.csv").write_text("t,accel.f_x,bogus\n0,1,2\n1,1,2\n")
    with pytest.raises(DiagnoseError, match="unknown column"):
        import_csv(tmp_path / "bad.csv", tmp_path / "bag2", "drop_rig", SETUP)


def test_noise_floor_of_a_smooth_signal_plus_white_noise() -> None:
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 2000)
    x = np.column_stack([np.sin(3 * t) + rng.normal(0, 0.01, t.size), t ** 2 + rng.normal(0, 0.2, t.size)])
    s = al.noise_floor(x)
    assert s[0] == pytest.approx(0.01, rel=0.1) and s[1] == pytest.approx(0.2, rel=0.1)


def test_locate_finds_a_bump_and_not_pure_noise() -> None:
    rng = np.random.default_rng(4)
    t = np.arange(0, 1, 1e-3)
    r = rng.normal(0, 1.0, (t.size, 2))
    r[:, 1] += 2.0 * ((t > 0.4) & (t < 0.6))
    found = locate({"accel": r}, {"accel": t}, {"accel": np.ones(2)}, {"accel": ("a", "b")}, threshold=6.0)
    assert [m.signal for m in found] == ["b"]
    assert abs(found[0].onset - 0.4) < 0.02 and abs(found[0].end - 0.6) < 0.03


def test_stlsq_recovers_a_sparse_law() -> None:
    rng = np.random.default_rng(5)
    X = rng.normal(size=(400, 6))
    y = 3.0 * X[:, 1] - 0.5 * X[:, 4] + rng.normal(0, 0.01, 400)
    w = stlsq(X, y, threshold=0.1)
    np.testing.assert_allclose(w, [0, 3.0, 0, 0, -0.5, 0], atol=0.01)


def test_library_has_eight_kinds_with_equations_and_absent_at_null() -> None:
    lib = candidate_library()
    assert len(lib) >= 8
    N = 2
    ctx = SimContext(g=9.81, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=N)
    s = {"pos": np.zeros((N, 3)), "quat": np.tile([0, 0, 0, 1.0], (N, 1)), "vel": np.zeros((N, 3)),
         "omega": np.zeros((N, 3)), "accel": np.tile([0, 0, 30.0], (N, 1)), "stroke": np.full((N, 4, 2), 0.01),
         "alpha_e": np.full((N, 4), 0.05), "pad_pos": np.zeros((N, 4, 3)), "pad_vel": np.ones((N, 4, 3)),
         "pad_force": np.tile([100.0, 0, 5000.0], (N, 4, 1)), "engine": np.full(N, 3000.0)}
    for cls in BUILTIN_CANDIDATES:
        assert "=" in (cls.__doc__ or ""), cls.name
        assert all(p.lo <= p.null <= p.hi for p in cls.params), cls.name
        term = cls(np.tile([p.null for p in cls.params], (N, 1)), ctx)
        for hook in ("body_wrench", "pad_force", "strut_force"):
            if hasattr(term, hook):
                for t in (0.0, 1e-3):
                    out = getattr(term, hook)(t, s)
                    for a in (out if isinstance(out, tuple) else (out,)):
                        assert np.allclose(a, 0.0), (cls.name, hook)
    names = {c.name for c in ALL_TRUTH}
    assert not names & set(lib), "truth effects and candidates must be distinct"


def test_plugins_by_dotted_path_and_clear_errors() -> None:
    cls = load_term("mars_lander_sim.diagnose.candidates:StrutFriction")
    assert cls.name == "strut_friction"
    with pytest.raises(DiagnoseError, match="dotted path"):
        load_term("no_colon_here")
    with pytest.raises(DiagnoseError, match="cannot load plug-in"):
        load_term("mars_lander_sim.diagnose.candidates:Nope")
    assert "strut_friction" in candidate_library(["mars_lander_sim.diagnose.candidates:StrutFriction"])


def test_kernel_accel_convention_is_what_the_tool_assumes() -> None:
    """The tool converts the recorded accel as kinematic (free flight reads -g); catch a change."""
    from mars_lander_sim.core.conditions import LandingConditions
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.diagnose.simchannels import KINEMATIC_ACCEL, rig_config, run_terms, specific_force

    cfg = rig_config(load_lander_config(), {"environment": {"gravity": 9.81, "engine": False}}, 1e-4, 5e-4, 0.02)
    run = run_terms(cfg, LandingConditions(v_x=2.0), (0.0, 0.0), [], 1)
    a_free = np.asarray(run.traj.accel[0, 2])
    assert KINEMATIC_ACCEL and a_free[2] == pytest.approx(-9.81, abs=1e-6)
    assert specific_force(a_free, 9.81)[2] == pytest.approx(0.0, abs=1e-6)


def test_a_recording_of_a_different_lander_is_refused(tmp_path) -> None:
    from mars_lander_sim.diagnose.fitting import Diagnoser

    rec = _recording()
    rec.setup["lander"]["main_body_kg"] = 1200.0
    with pytest.raises(DiagnoseError, match="different lander"):
        Diagnoser().fit(rec)


def test_outputs_never_go_into_the_input_bag(tmp_path) -> None:
    from mars_lander_sim.diagnose.report import write_outputs

    (tmp_path / "bag").mkdir()
    with pytest.raises(DiagnoseError, match="never writes into its input"):
        write_outputs(object(), tmp_path / "bag" / "out", source=tmp_path / "bag")


def test_shape_parameters_get_a_fine_grid_and_linear_amplitudes() -> None:
    """Variable projection (docs/diagnose.md step 4): slosh f_s on 16 geometric values 0.5-12 Hz,
    zeta and h_s held at null, m_s (index 0) solved linearly; a term without shape params: None."""
    from mars_lander_sim.diagnose.grid import grid_points as _grid, shape_points as _shape_points
    lib = candidate_library()
    pts, amp = _shape_points(lib["propellant_slosh"])
    f = np.array([x[1] for x in pts])
    assert amp == [0] and len(pts) == 16
    assert f[0] == pytest.approx(0.5) and f[-1] == pytest.approx(12.0)
    assert np.allclose(f[1:] / f[:-1], (12.0 / 0.5) ** (1 / 15))
    assert all(x[0] == 0.0 and x[2] == 0.05 and x[3] == 0.2 for x in pts)
    assert _shape_points(lib["com_offset"]) is None and len(_grid(lib["com_offset"], 5)) == 8


def test_com_offset_moves_the_tracked_point_with_the_attitude() -> None:
    """The pose channel tracks the CoM: predicted p_CoM = p + R r (candidates.ComOffset)."""
    from types import SimpleNamespace

    from scipy.spatial.transform import Rotation

    from mars_lander_sim.diagnose.simchannels import SimRun, raw_channels
    T = 6
    q = np.tile(Rotation.from_euler("z", 90, degrees=True).as_quat(), (1, T, 1))
    traj = SimpleNamespace(t=np.arange(T) * 5e-4, pos=np.zeros((1, T, 3)), vel=np.zeros((1, T, 3)), quat=q,
                           omega=np.zeros((1, T, 3)), accel=np.zeros((1, T, 3)), stroke=np.zeros((1, T, 8)),
                           pad_force=np.zeros((1, T, 4, 3)))
    ctx = SimContext(g=9.81, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=1, cfg=None)
    term = candidate_library()["com_offset"](np.array([[0.02, 0.0]]), ctx)
    plain = raw_channels(SimRun(traj=traj, terms=[], ctx=ctx, t_touch=np.zeros(1)), 0, DROP_RIG, 0.0)
    moved = raw_channels(SimRun(traj=traj, terms=[term], ctx=ctx, t_touch=np.zeros(1)), 0, DROP_RIG, 0.0)
    d = moved["pose"].raw["pos"] - plain["pose"].raw["pos"]
    assert np.allclose(d, [0.0, 0.02, 0.0], atol=1e-12)


def test_probed_term_acts_alike_and_reports_when_it_starts_to_act() -> None:
    """onset.probed wraps the hooks of any term; term_onset is the first instant above 5 % of peak."""
    from mars_lander_sim.diagnose.onset import probed, term_onset

    ctx = SimContext(g=9.81, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=2, cfg=None)
    cls = candidate_library()["strut_friction"]
    theta = np.array([[800.0, 2000.0], [0.0, 0.0]])
    plain, probe = cls(theta, ctx), probed(cls)(theta, ctx)
    assert probe.name == cls.name and probe.params == cls.params
    for t in np.arange(0.0, 0.3, 1e-3):
        stroke = np.full((2, 4, 2), 0.05 * max(t - 0.1, 0.0))  # the struts start to move at 0.1 s
        s = {"stroke": stroke}
        assert np.array_equal(plain.strut_force(t, s), probe.strut_force(t, {"stroke": stroke.copy()}))
    assert term_onset(probe, 0) == pytest.approx(0.101, abs=1.5e-3)
    assert term_onset(probe, 1) is None  # sample 1 has the term absent: no onset


def test_free_flight_rates_are_body_rates_at_a_large_heading() -> None:
    """estimate_conditions fits body rates on the rotation group, not Euler-angle slopes: at
    theta_X = 40 deg the Z-X-Y angle slopes differ from the body rates by ~0.3 deg/s here."""
    from scipy.spatial.transform import Rotation

    from mars_lander_sim.common import frames

    w_c = np.deg2rad([0.4, 0.6, -0.8])  # control-axis rates, rad/s
    R0 = frames.R_world_from_body_zxy(np.deg2rad(0.3), np.deg2rad(40.0), np.deg2rad(-0.5))
    w_b = frames.body_from_control_vectors(w_c)
    t = np.arange(0.0, 0.12, 2e-3)
    rots = Rotation.from_matrix(R0) * Rotation.from_rotvec(np.outer(t, w_b))
    rec = Recording(profile=DROP_RIG, setup=dict(SETUP))
    pos = np.column_stack([t, 0 * t, 1.0 - 2.9 * t - 0.5 * 9.81 * t * t])
    rec.channels["pose"] = ChannelData(t=t + 50.0, raw={"pos": pos, "quat": rots.as_quat()})
    est = al.estimate_conditions(rec, 50.0, 50.2, dict(SETUP["planned_conditions"]), 9.81)
    got = [est["omega_x_dps"], est["omega_y_dps"], est["omega_z_dps"]]
    assert np.allclose(got, np.rad2deg(w_c), atol=1e-6)
    assert [est["theta_x_deg"], est["theta_y_deg"], est["theta_z_deg"]] == pytest.approx([40.0, -0.5, 0.3], abs=1e-6)
    slopes = np.polyfit(t, np.unwrap(frames.control_angles_from_R(rots.as_matrix()), axis=0), 1)[0]
    assert np.max(np.abs(np.rad2deg(slopes) - np.rad2deg(w_c))) > 0.1  # what the old estimate used


# ---------------------------------------------------------------------- the decision (issue 16)
class _Lin:
    """A one-parameter candidate for the decision tests (no hooks: no leg, no rival form)."""

    name = "lin"
    from mars_lander_sim.core.extensions.plugins import Param as _P
    params = (_P("a", "1", -5.0, 5.0, 1.0),)


def _fake_diagnoser(z0: np.ndarray, labels: list[tuple[str, str]], simulate, J: np.ndarray, z_fit: np.ndarray):
    """The attributes acceptance() reads, over a toy 'simulator' simulate(theta) -> z."""
    from types import SimpleNamespace

    n = z0.size
    chans = sorted({c for c, _ in labels})
    return SimpleNamespace(
        _zsignals=lambda: labels, _z_nominal=z0, library_={"lin": _Lin},
        mismatches_=[SimpleNamespace(channel=c, leg=None) for c in chans],
        fit_state_={"lin": SimpleNamespace(J=J, z=z_fit)},
        _batch_z=lambda rows: [simulate(np.asarray(th, dtype=float)) for _nm, th in rows],
        _zblocks=lambda: np.floor(np.arange(n) / 50.0), _zbasis=lambda: np.zeros((n, 1)))


def test_holdout_judges_a_channel_against_its_allowance_only_where_the_term_explains_it() -> None:
    """acceptance check 2: a channel the term does not explain in sample (the true CoM offset
    makes the pose worse than the nominal, benchmark seed 4) cannot reject it; a channel it
    explains in sample, predicted by the refit without it far worse than the nominal, does."""
    from mars_lander_sim.diagnose.acceptance import acceptance

    rng = np.random.default_rng(3)
    na, nb = 400, 400
    labels = [("a", "s")] * na + [("b", "s")] * nb
    ja = np.concatenate([np.ones(na), np.zeros(nb)])
    jb = np.concatenate([np.zeros(na), np.full(nb, 0.01)])
    noise = rng.normal(size=na + nb)
    # (1) b is made worse by the term (bias it cannot explain): still named
    z0 = noise - 1.0 * ja + 0.5 * np.concatenate([np.zeros(na), (-1.0) ** np.arange(nb)])  # b: not the term's
    sim = lambda th: z0 + th[0] * (ja + 30.0 * jb)  # noqa: E731
    th = np.array([1.0])
    out = acceptance(_fake_diagnoser(z0, labels, sim, (ja + 30.0 * jb)[:, None], sim(th)), sim(th), "lin", th)
    hb = next(h for h in out["holdout"] if h["held_out"] == "b")
    assert hb["chi2_fit"] > hb["chi2_nominal"] and not hb["informative"] and out["ok"]
    # (2) b explained in sample at the joint fit, but any other value of the parameter spoils it
    th_fit = np.array([0.9])
    z0 = noise - 1.0 * ja + 3.0 * np.concatenate([np.zeros(na), np.ones(nb)])

    def sim2(t: np.ndarray) -> np.ndarray:
        z = z0 + t[0] * ja
        z[na:] = noise[na:] + 0.5 + 50.0 * abs(t[0] - th_fit[0])
        return z
    out = acceptance(_fake_diagnoser(z0, labels, sim2, (ja + jb)[:, None], sim2(th_fit)), sim2(th_fit), "lin", th_fit)
    hb = next(h for h in out["holdout"] if h["held_out"] == "b")
    assert hb["informative"] and hb["failed"] and not out["ok"]
    assert hb["chi2_held_out"] - hb["chi2_nominal"] > hb["allowance"]


def test_near_alternatives_tied_out_of_sample_make_the_verdict_ambiguous() -> None:
    """acceptance.separation: two forms that fit alike out of sample are tied; a form that is
    clearly worse on the held-out time blocks is separated."""
    from types import SimpleNamespace

    from mars_lander_sim.diagnose.acceptance import separation

    rng = np.random.default_rng(5)
    n = 2000
    t = np.linspace(0.0, 1.0, n)
    zn = rng.normal(size=n)
    J1 = np.sin(8 * t)[:, None]
    J2 = (np.sin(8 * t) + 0.02 * np.cos(3 * t))[:, None]  # nearly the same response
    J3 = np.cos(23 * t)[:, None]                          # another one
    z_fit = zn.copy()
    st = {"one": SimpleNamespace(J=J1, z=z_fit), "two": SimpleNamespace(J=J2, z=zn + 0.02 * rng.normal(size=n)),
          "three": SimpleNamespace(J=J3, z=zn + 2.0 * np.sin(8 * t))}
    d = SimpleNamespace(fit_state_=st, _zblocks=lambda: np.floor(t / 0.05))
    out = separation(d, "one", z_fit, ["two", "three"])
    assert out["tied"] == ["two"]
    assert [a["separated"] for a in out["alternatives"]] == [False, True]


def test_benchmark_counts_an_ambiguous_verdict_as_no_name_and_not_as_a_wrong_one() -> None:
    from mars_lander_sim.diagnose.benchmark import summarise

    rows = [{"answer": "pad_friction", "verdict": "ambiguous", "ambiguous": ["soil_stiffness", "pad_friction"],
             "named_first": False, "seconds": 1.0},
            {"answer": "mass_error", "verdict": "com_offset", "named_first": False, "seconds": 1.0},
            {"answer": "none", "verdict": "none", "named_first": True, "seconds": 1.0}]
    s = summarise(rows)
    assert s["wrong_name"] == 1 and s["ambiguous"] == 1 and s["ambiguous_with_answer"] == 1
    assert s["named_first"] == 0.0 and s["false_alarms"] == 0


def test_polish_steps_over_small_scale_chatter() -> None:
    """polish.py: on a residual with chatter at 1 % of a scale (the contact's micro-slip bursts),
    wide central differences reach the optimum of the smooth part."""
    from mars_lander_sim.diagnose.polish import polish

    class Two:
        from mars_lander_sim.core.extensions.plugins import Param as _P
        params = (_P("x", "m", -0.08, 0.08, 0.01), _P("y", "m", -0.08, 0.08, 0.01))

    rng = np.random.default_rng(2)
    A = rng.normal(size=(500, 2)) * 1000.0  # 5 mm off: ~5 noise units per element
    base = rng.normal(size=500)
    truth = np.array([-0.0186, -0.0188])
    wiggle = rng.normal(size=500)

    def evaluate(rows):
        # chatter of period 0.2 mm (0.02 scale): its slope, 1.5e4 per m, swamps A's at 0.1 mm steps
        return [base + A @ (th - truth) + 0.5 * np.sin(3.0e4 * (th[0] + 0.7 * th[1])) * wiggle for _nm, th in rows]
    x, z, J, c = polish("two", Two, np.array([-0.0155, -0.0121]), evaluate)
    assert np.max(np.abs(x - truth)) < 5e-4  # 0.05 scale; start 6.7 mm off
    z_start = evaluate([("two", np.array([-0.0155, -0.0121]))])[0]
    assert c < 0.2 * float(z_start @ z_start)
    assert J.shape == (500, 2) and np.linalg.norm(J - A) < 0.2 * np.linalg.norm(A)  # 0.01-scale steps: ~15x off


def test_config_equivalent_candidates_have_an_exact_config_form() -> None:
    """configfit: mass_error, com_offset and pad_friction stand for config changes; the exact form
    is that config (the leg-local and the other terms have none)."""
    from types import SimpleNamespace

    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.diagnose.configfit import config_cfg, has_config_form
    from mars_lander_sim.diagnose.sensors import full_candidate_library, LEG_CANDIDATES

    lib = {**full_candidate_library(), **{c.name: c for cs in LEG_CANDIDATES.values() for c in cs}}
    assert sorted(n for n, c in lib.items() if has_config_form(c)) == ["com_offset", "mass_error", "pad_friction"]
    cfg = load_lander_config()
    d = SimpleNamespace(library_=lib, cfg_run_=cfg)
    c = config_cfg(d, "com_offset", np.array([0.01, -0.02]))
    assert list(c.mass.com_offset)[:2] == pytest.approx([cfg.mass.com_offset[0] + 0.01, cfg.mass.com_offset[1] - 0.02])
    assert config_cfg(d, "mass_error", np.array([30.0])).mass.main_body == pytest.approx(cfg.mass.main_body + 30.0)
    assert config_cfg(d, "pad_friction", np.array([-0.03])).contact.mu == pytest.approx(cfg.contact.mu - 0.03)


def test_a_rival_clearly_worse_out_of_sample_does_not_tie_even_below_n() -> None:
    """acceptance.rival_as_good: fresh seed 19 rec_006 (one-leg friction 3921, gear-spring rival
    9097, n = 14031) is not a tie; a rival within 1.25x of the excess or 5 sqrt(2n) is."""
    from mars_lander_sim.diagnose.acceptance import rival_as_good

    assert not rival_as_good(9097.0, 3921.0, 14031)
    assert rival_as_good(4300.0, 3921.0, 14031)               # within 5 sqrt(2n) = 838
    assert rival_as_good(22000.0, 21000.0, 14031)             # excess 7969 < 1.25 x 6969
    assert not rival_as_good(30000.0, 21000.0, 14031)
    assert rival_as_good(11719.0, 597200.0, 14031)            # the rival better (outside seed 41)

"""bagio: rosbag2 v9 MCAP bags with the Jazzy typestore and embedded custom schemas."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from mars_lander_sim.ros import bag_eval, bagio, graphmsgs
from mars_lander_sim.common.errors import BagError

REPO = Path(__file__).resolve().parents[1]


def _snapshot(k: int) -> dict[str, np.ndarray]:
    """A made-up but fully populated one-sample state, distinct for each k."""
    rng = np.random.default_rng(k)
    q = rng.normal(size=4)
    return {
        "pos": rng.normal(size=(1, 3)), "quat": (q / np.linalg.norm(q))[None],
        "vel": rng.normal(size=(1, 3)), "omega": rng.normal(size=(1, 3)),
        "accel": rng.normal(size=(1, 3)), "stroke": rng.random(size=(1, 4, 2)),
        "alpha_e": rng.random(size=(1, 4)), "shift_e": rng.random(size=(1, 4)),
        "pad_pos": rng.normal(size=(1, 4, 3)), "pad_force": rng.normal(size=(1, 4, 3)),
        "engine": rng.random(size=1) * 3000, "thrust": rng.random(size=(1, 10)) * 20,
        "phase": np.array([min(k, 5)], dtype=np.uint8),
    }


def _make_bag(path: Path, n: int = 6) -> list[dict[str, np.ndarray]]:
    snaps = [_snapshot(k) for k in range(n)]
    with bagio.BagWriter(path) as w:
        for k, s in enumerate(snaps):
            t_ns = k * 10_000_000
            w.write("/clock", t_ns, graphmsgs.clock_msg(t_ns))
            w.write(bagio.STATE_TOPIC, t_ns, graphmsgs.state_msg(t_ns, k, s))
            data = w.store.serialize_cdr(graphmsgs.thrust_msg(t_ns, k, s["thrust"][0]),
                                         bagio.TOPIC_TYPES["/gnc/thrust_cmd"])
            w.add_topic("/gnc/thrust_cmd", bagio.TOPIC_TYPES["/gnc/thrust_cmd"])
            w.write_raw("/gnc/thrust_cmd", t_ns, data)
    return snaps


def _digest(path: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(path.iterdir())}


def test_roundtrip_values_and_integer_stamps(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    snaps = _make_bag(bag)
    with bagio.BagReader(bag) as r:
        assert r.topics["/lander/state"] == "mars_lander_msgs/msg/LanderState"
        assert r.counts == {"/clock": 6, "/lander/state": 6, "/gnc/thrust_cmd": 6}
        states = [(t, m) for _, t, m in r.messages([bagio.STATE_TOPIC])]
        cmds = [m for _, _, m in r.messages(["/gnc/thrust_cmd"])]
    assert [t for t, _ in states] == [k * 10_000_000 for k in range(6)]
    for k, (t_ns, m) in enumerate(states):
        assert graphmsgs.stamp_ns(m.header) == t_ns and m.sequence == k
        np.testing.assert_array_equal(m.strut_stroke, snaps[k]["stroke"][0].reshape(8))
        assert m.pose.orientation.w == snaps[k]["quat"][0, 3]
        assert m.footpad_force[2].y == snaps[k]["pad_force"][0, 2, 1]
        np.testing.assert_array_equal(cmds[k].thrust, snaps[k]["thrust"][0])


def test_custom_type_hash_matches_rosidl() -> None:
    share = REPO / "install" / "mars_lander_msgs" / "share" / "mars_lander_msgs" / "msg"
    files = sorted(share.glob("*.json"))
    if not files:
        pytest.skip("mars_lander_msgs not built (make setup)")
    for f in files:
        rosidl = json.loads(f.read_text())["type_hashes"][0]
        assert bagio.typestore().hash_rihs01(rosidl["type_name"]) == rosidl["hash_string"]


def test_service_types_registered_under_rosidl_names() -> None:
    store = bagio.typestore()
    assert "mars_lander_msgs/srv/GetPatch_Request" in store.fielddefs
    assert "mars_lander_msgs/srv/GetHeights_Response" in store.fielddefs


def test_bag_opens_in_mcap_library_with_embedded_schemas(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    _make_bag(bag, n=4)
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {s.name: s for s in summary.schemas.values()}
        state = schemas["mars_lander_msgs/msg/LanderState"]
        assert state.encoding == "ros2msg"
        # the dependent types travel inside the schema text, so any reader can decode it
        assert b"MSG: geometry_msgs/Pose" in state.data and b"float64[8] strut_stroke" in state.data
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        seen = [(ch.topic, m.log_time) for _, ch, m in reader.iter_messages()]
    assert len(seen) == 12 and ("/lander/state", 30_000_000) in seen


def test_decodes_without_project_definitions(tmp_path: Path, monkeypatch) -> None:
    """A reader whose default typestore lacks mars_lander_msgs still decodes (schemas)."""
    bag = tmp_path / "b"
    snaps = _make_bag(bag, n=2)
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        conn = next(c for c in r.connections if c.topic == "/lander/state")
        raw = [d for _, _, d in r.messages([conn])]
        msg = r.deserialize(raw[1], conn.msgtype)
    assert msg.applied_thrust[3] == snaps[1]["thrust"][0, 3]


def test_cdr_stamp_of_raw_bytes() -> None:
    t_ns = 3 * 10**9 + 123_456_789
    store = bagio.typestore()
    for msg, typ in ((graphmsgs.clock_msg(t_ns), "rosgraph_msgs/msg/Clock"),
                     (graphmsgs.phase_msg(t_ns, 3), "mars_lander_msgs/msg/PhaseEvent")):
        assert bagio.starts_with_stamp(typ)
        assert bagio.cdr_stamp_ns(store.serialize_cdr(msg, typ)) == t_ns
    with pytest.raises(BagError, match="too short"):
        bagio.cdr_stamp_ns(b"\x00\x01\x00\x00")


def test_reading_never_modifies_the_bag(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    _make_bag(bag)
    before = _digest(bag)
    bagio.read_messages(bag)
    bagio.load_states(bag)
    assert _digest(bag) == before


def test_error_path_missing(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="bag not found"):
        bagio.BagReader(tmp_path / "nope")


def test_error_not_a_bag(tmp_path: Path) -> None:
    (tmp_path / "d").mkdir()
    with pytest.raises(BagError, match="no metadata.yaml"):
        bagio.BagReader(tmp_path / "d")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(BagError, match="neither a bag directory"):
        bagio.BagReader(tmp_path / "x.txt")
    (tmp_path / "fake.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="does not start with the MCAP magic"):
        bagio.BagReader(tmp_path / "fake.mcap")


def test_error_truncated_mcap(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    _make_bag(bag)
    (mcap_file,) = bag.glob("*.mcap")
    data = mcap_file.read_bytes()
    mcap_file.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match="truncated bag"):
        bagio.load_states(bag)


def test_error_missing_topic(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    with bagio.BagWriter(bag) as w:
        w.write("/clock", 0, graphmsgs.clock_msg(0))
    with pytest.raises(BagError, match=r"no messages on /lander/state \(topics: /clock\)"):
        bag_eval.load_trajectory(bag)
    with pytest.raises(BagError, match="no messages on /lander/observations"):
        bag_eval.load_recorded_observations(bag)


def test_error_wrong_type_on_topic(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    with bagio.BagWriter(bag) as w:
        w.write(bagio.STATE_TOPIC, 0, graphmsgs.pose_msg(0, np.zeros(3), np.array([0, 0, 0, 1.0])))
    with pytest.raises(BagError, match="has type geometry_msgs/msg/PoseStamped, expected"):
        bag_eval.load_trajectory(bag)


def test_writer_refuses_existing_path_and_type_change(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    bag.mkdir()
    with pytest.raises(BagError, match="exists already"):
        bagio.BagWriter(bag)
    with bagio.BagWriter(tmp_path / "c") as w:
        w.add_topic("/x", "rosgraph_msgs/msg/Clock")
        with pytest.raises(BagError, match="already has type"):
            w.add_topic("/x", "sensor_msgs/msg/Imu")
        with pytest.raises(BagError, match="unknown message type"):
            w.add_topic("/y", "nope_msgs/msg/Nope")
        with pytest.raises(BagError, match="integer ns"):
            w.write_raw("/x", 0.5, b"")  # type: ignore[arg-type]



def test_cli_evaluate_and_bag_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mars_lander_sim.cli.main import main

    example = REPO / "bags" / "nominal"
    assert main(["evaluate", str(example), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    from mars_lander_sim.core.obs_schema import KEYS
    rec = out["observations"]
    assert tuple(rec) == KEYS and (out["stable"], out["failure"]) == (rec["stable"], rec["failure"])
    direct = bag_eval.evaluate_bag(example)
    assert rec["alpha_e_max_deg"] == pytest.approx(np.rad2deg(direct.alpha_e_max[0]), rel=1e-12)
    assert rec["l_min_m"] == pytest.approx(direct.l_min[0], rel=1e-12)
    assert main(["bag", "info", str(example)]) == 0
    assert "/lander/state" in capsys.readouterr().out
    assert main(["evaluate", str(tmp_path / "missing")]) == 2
    assert "mars-lander: error: bag not found" in capsys.readouterr().err
    bag = tmp_path / "b"
    _make_bag(bag)  # states but no /terrain/description
    assert main(["evaluate", str(bag)]) == 2
    assert "no messages on /terrain/description" in capsys.readouterr().err


def test_written_bags_carry_crcs_and_read_back_identically(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    snaps = _make_bag(bag, n=40)
    (mcap_file,) = bag.glob("*.mcap")
    check = bagio.verify_mcap(mcap_file)
    assert check.verified and check.chunks >= 1 and check.chunks_with_crc == check.chunks
    with mcap_file.open("rb") as fh:  # the mcap library's own CRC validation agrees
        assert sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages()) == 3 * len(snaps)
    states = bagio.load_states(bag)
    assert [t for t, _ in states] == [k * 10_000_000 for k in range(40)]


def _flip(src: Path, dst: Path, n: int, seed: int, lo: float = 0.0, hi: float = 1.0) -> Path:
    import shutil

    shutil.copytree(src, dst)
    (f,) = dst.glob("*.mcap")
    data = bytearray(f.read_bytes())
    rng = np.random.default_rng(seed)
    for i in rng.choice(np.arange(int(lo * len(data)), int(hi * len(data))), n, replace=False):
        data[i] ^= 0xFF
    f.write_bytes(bytes(data))
    return dst


def test_corrupted_bag_is_refused_by_name(tmp_path: Path) -> None:
    """Issue 11 item 9: a bag with 200 flipped bytes evaluated with exit 0 and wrong numbers."""
    import shutil

    good = tmp_path / "good"
    shutil.copytree(REPO / "bags" / "nominal", good)
    (f,) = good.glob("*.mcap")
    bagio.add_crcs(f)  # the committed example predates the CRCs
    assert bagio.verify_mcap(f).verified
    assert bag_eval.evaluate_bag(good).as_records() == bag_eval.evaluate_bag(REPO / "bags" / "nominal").as_records()
    bad = _flip(good, tmp_path / "bad", 200, seed=0, lo=0.01, hi=0.9)
    before = _digest(bad)
    with pytest.raises(BagError, match=r"corrupt bag: .*bad/nominal\.mcap: chunk \d+ \(log time [0-9.]+ \.\. [0-9.]+ s\) "
                                       r"fails its CRC check"):
        bag_eval.evaluate_bag(bad)
    assert _digest(bad) == before  # refused without touching it
    for k in range(30):  # any single flipped bit anywhere is refused, never read
        one = tmp_path / f"one{k}"
        shutil.copytree(good, one)
        (g,) = one.glob("*.mcap")
        data = bytearray(g.read_bytes())
        data[int(np.random.default_rng(k).integers(len(data)))] ^= 1 << (k % 8)
        g.write_bytes(bytes(data))
        with pytest.raises(BagError, match=r"nominal\.mcap"):
            with bagio.BagReader(one) as reader:
                list(reader.raw_messages())


def test_bag_with_an_older_state_layout_is_refused_naming_the_field(tmp_path: Path) -> None:
    """Issue 11 item 8: an older LanderState schema gave an AttributeError traceback."""
    import re

    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    store = get_typestore(Stores.ROS2_JAZZY)
    root = bagio.msg_defs_dir()
    types: dict = {}
    for p in sorted((root / "msg").glob("*.msg")):
        text = p.read_text()
        if p.stem == "LanderState":
            text = re.sub(r"^float64\[4\] buffer_rod_shift\s*$", "", text, flags=re.M)
        types.update(get_types_from_msg(text, f"mars_lander_msgs/msg/{p.stem}"))
    store.register(types)
    cls = store.types["mars_lander_msgs/msg/LanderState"]
    assert "buffer_rod_shift" not in cls.__dataclass_fields__
    full = graphmsgs.state_msg(0, 0, _snapshot(0))
    old = cls(**{f: getattr(full, f) for f in cls.__dataclass_fields__})
    bag = tmp_path / "old"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection(bagio.STATE_TOPIC, "mars_lander_msgs/msg/LanderState", typestore=store)
        w.write(conn, 0, store.serialize_cdr(old, "mars_lander_msgs/msg/LanderState"))
    with pytest.raises(BagError, match=r"/lander/state was recorded with another mars_lander_msgs/msg/LanderState "
                                       r"layout \(no field 'buffer_rod_shift'"):
        bagio.load_states(bag)


def test_bag_info_shows_the_span_of_the_messages(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mars_lander_sim.cli.main import main

    bag = tmp_path / "b"
    _make_bag(bag, n=301)  # 0 .. 3.0 s
    assert main(["bag", "info", str(bag), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert (info["start_ns"], info["end_ns"]) == (0, 3_000_000_000) and info["crc_verified"]
    assert info["topics"][bagio.STATE_TOPIC]["count"] == 301
    assert main(["bag", "info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "t = 0.000 .. 3.000 s (3.000 s)" in out and "integrity: CRC-verified" in out


def test_observation_schema_units_and_null() -> None:
    """Issue 11 item 13: one schema, units in the key names, null (not NaN) for a missing value."""
    from mars_lander_sim.core.criteria import Observations
    from mars_lander_sim.core.obs_schema import KEYS, UNITS, observation_record, observation_records, si_values

    obs = Observations(l_min=np.array([0.3, np.nan]), h_min=np.array([0.4, 0.2]),
                       alpha_e_max=np.array([np.pi / 6, 0.0]), d_s_max=np.array([0.01, 0.0]),
                       a_max=np.array([70.0, np.inf]), psi=np.array([np.pi / 180, 0.0]),
                       stable=np.array([True, False]), failure=np.array(["none", "overturning"]))
    rec = observation_record(obs, 0)
    assert tuple(rec) == KEYS and UNITS["alpha_e_max_deg"] == "deg" and UNITS["a_max_m_s2"] == "m/s^2"
    assert rec["alpha_e_max_deg"] == pytest.approx(30.0, rel=1e-12) and rec["psi_deg"] == pytest.approx(1.0)
    second = observation_records(obs)[1]
    assert second["l_min_m"] is None and second["a_max_m_s2"] is None
    text = json.dumps(second, allow_nan=False)  # strict JSON: no bare NaN
    assert "NaN" not in text and json.loads(text)["failure"] == "overturning"
    back = si_values(rec)
    assert back["alpha_e_max"] == pytest.approx(np.pi / 6, rel=1e-12) and back["stable"] is True
    assert np.isnan(si_values(second)["l_min"])

"""cdrpack: the dynamics node's batch CDR encoder gives rosbags' bytes; bulk decoding reads them back."""
from __future__ import annotations

import numpy as np
import pytest

from mars_lander_sim.common.errors import BagError
from mars_lander_sim.core.landing_spec import LandingSpec
from mars_lander_sim.ros import bagio, graphmsgs as gm
from mars_lander_sim.ros.cdrpack import FixedLayout, Packers, state_channels
from mars_lander_sim.ros.lockstep import LockstepRun


def _drive(raw: bool, t_end: float = 0.6) -> list[tuple[str, object]]:
    """near-tip for t_end s (contact, shutdown, thruster window, phase events), fixed thrusts."""
    spec = LandingSpec.resolve("near-tip", None, t_end=t_end)
    run = LockstepRun(spec.cfg, spec.conditions, spec.surface, spec.site_xy,
                      thrusters_on=spec.thrusters_on, t_end=spec.t_end, raw=raw)
    out = list(run.start())
    while not run.done:
        out += run.sensor_messages()
        out += run.apply(np.linspace(0.5, 5.0, 10))
    return out


def test_raw_messages_are_rosbags_bytes_of_the_same_messages() -> None:
    store = bagio.typestore()
    slow, fast = _drive(False), _drive(True)
    assert [t for t, _ in slow] == [t for t, _ in fast]
    assert sum(t == "/lander/phase" for t, _ in slow) >= 2  # events interleaved in time order
    n_raw = 0
    for (topic, msg), (_, got) in zip(slow, fast):
        want = bytes(store.serialize_cdr(msg, msg.__msgtype__))
        if isinstance(got, bytes):
            n_raw += 1
            assert got == want, topic
        else:
            assert bytes(store.serialize_cdr(got, got.__msgtype__)) == want, topic
    assert n_raw > 600


def test_bulk_decode_equals_the_message_objects() -> None:
    store = bagio.typestore()
    fast = _drive(True, 0.3)
    blobs = [b for t, b in fast if t == "/lander/state"]
    layout = FixedLayout(store, "mars_lander_msgs/msg/LanderState", {"header.frame_id": "world"})
    arr = layout.decode(blobs)
    assert arr is not None and len(arr) == len(blobs)
    msgs = [(gm.stamp_ns(m.header), m) for m in (store.deserialize_cdr(b, gm.STATE_TYPE) for b in blobs)]
    spec = LandingSpec.resolve("near-tip", None, t_end=0.3)
    slow = gm.trajectory_from_states(msgs, spec.cfg)
    quick = state_channels(arr)
    for key, v in quick.items():
        np.testing.assert_array_equal(v, getattr(slow, key), err_msg=key)
    assert np.array_equal(arr["phase"], slow.phase[0])


def test_other_layouts_are_not_decoded_in_bulk() -> None:
    store = bagio.typestore()
    pk = Packers(store)
    good = pk.states(np.array([0, 10**6]), np.array([0, 1]),
                     {k: np.zeros((1, 2, *s)) for k, s in (("pos", (3,)), ("quat", (4,)), ("vel", (3,)),
                                                           ("omega", (3,)), ("accel", (3,)), ("stroke", (4, 2)),
                                                           ("alpha_e", (4,)), ("shift_e", (4,)), ("pad_pos", (4, 3)),
                                                           ("pad_force", (4, 3)), ("engine", ()), ("thrust", (10,)))},
                     np.array([0, 1]))
    other = bytearray(good[0])
    other[16:21] = b"wxrld"  # same length, another frame_id
    assert pk.state_layout.decode(good) is not None
    assert pk.state_layout.decode([good[0], bytes(other)]) is None
    assert pk.state_layout.decode([good[0] + b"\x00" * 3]) is not None  # DDS payload padding
    assert pk.state_layout.decode([good[0] + b"\x00" * 9]) is None
    assert pk.state_layout.decode([good[0][:-1]]) is None


def test_a_layout_needs_every_string_and_no_sequences() -> None:
    store = bagio.typestore()
    with pytest.raises(BagError, match="string field header.frame_id needs a constant value"):
        FixedLayout(store, "sensor_msgs/msg/Imu")
    with pytest.raises(BagError, match="is a sequence; no fixed layout"):
        FixedLayout(store, "mars_lander_msgs/msg/TerrainDescription", {"header.frame_id": "world", "preset": "",
                                                                          "source": ""})


@pytest.mark.parametrize("little", [True, False])
@pytest.mark.parametrize("frame_id", ["", "base_link", "imu_link_of_another_vendor"])
def test_imu_and_command_fields_read_from_any_frame_id_and_byte_order(frame_id: str, little: bool) -> None:
    """The GNC's and the dynamics' hot path (decode_imu, decode_thrust_command) read the fields
    rosbags wrote, whatever the frame_id's length (alignment) and byte order."""
    from mars_lander_sim.ros.cdrpack import decode_imu, decode_thrust_command

    store = bagio.typestore()
    t_ns = 3 * 10**9 + 140_000_000
    quat, omega = np.array([0.1, -0.2, 0.3, 0.92]), np.array([1.5, -2.5, 3.5])
    imu = gm.imu_msg(t_ns, quat, omega, np.array([0.0, 0.0, 3.7]))
    imu.header.frame_id = frame_id
    imu.orientation_covariance[:] = 7.0  # a field between orientation and rates
    got = decode_imu(bytes(store.serialize_cdr(imu, imu.__msgtype__, little_endian=little)))
    assert got == (t_ns, tuple(quat), tuple(omega))
    cmd = gm.thrust_msg(t_ns, 12345, np.linspace(0.5, 20.0, 10))
    cmd.header.frame_id = frame_id
    t, seq, thrust = decode_thrust_command(bytes(store.serialize_cdr(cmd, cmd.__msgtype__, little_endian=little)))
    assert (t, seq) == (t_ns, 12345) and np.array_equal(thrust, np.linspace(0.5, 20.0, 10))


def test_command_encoding_is_rosbags_bytes_and_other_bytes_are_refused() -> None:
    """encode_thrust_command (the GNC nodes' answer) gives rosbags' bytes of the same
    ThrusterCommand; what is not plain CDR (too short, XCDR2 encapsulation) decodes to None,
    so the nodes fall back to rclpy's deserialisation."""
    from mars_lander_sim.ros.cdrpack import decode_imu, decode_thrust_command, encode_thrust_command

    store = bagio.typestore()
    thrust = np.array([0.0, 20.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 200.0])
    want = bytes(store.serialize_cdr(gm.thrust_msg(7 * 10**9 + 5, 42, thrust), bagio.TOPIC_TYPES["/gnc/thrust_cmd"]))
    assert encode_thrust_command(7, 5, 42, thrust) == want
    assert decode_thrust_command(want[:60]) is None and decode_imu(want[:10]) is None
    assert decode_thrust_command(b"\x00\x07" + want[2:]) is None  # not CDR little/big endian

"""Recording profiles: which channels a drop-test rig or a flight lander records (docs/icd.md).

A profile lists channels; a channel is one topic with one message type, a nominal sample rate,
a frame and the *signals* it carries (the numbers the diagnosis compares with the simulation),
each with a unit, a white-noise standard deviation and a bias spread (used by the corpus
generator; the diagnosis estimates the noise floor from the data itself).

Drop-test rig (paper Section 5): a high-speed camera gives the body pose at 500 Hz, from which
the position, the attitude (theta_X, theta_Y, theta_Z, Section 3.1) and H_M (distance from O_m
to the landing plane) follow; one stroke sensor per secondary strut at 1 kHz; a body
accelerometer at 1 kHz. Flight: an IMU (attitude estimate, rates, specific force) at 200 Hz and
the four footpad touchdown switches at 100 Hz.

Every quantity is SI: m, rad, s, m/s^2, rad/s.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from mars_lander_sim.common.errors import DiagnoseError

MSGS = "mars_lander_msgs/msg"

#: Signals of the eight strut strokes, leg-major (leg 1 strut 1 = "stroke_1_1"), m.
STROKE_SIGNALS = tuple(f"stroke_{leg}_{k}" for leg in range(1, 5) for k in (1, 2))


@dataclass(frozen=True)
class ChannelSpec:
    """One recorded channel.

    Attributes:
        name: short name used in reports ("pose", "strokes", "accel", "imu", "touchdown").
        topic: ROS topic.
        msgtype: ROS message type (rosbags spelling, e.g. "sensor_msgs/msg/Imu").
        rate_hz: nominal sample rate, Hz.
        frame_id: header.frame_id written in every message.
        signals: names of the numbers the channel carries, in order.
        units: one unit per signal.
        noise: white-noise standard deviation per signal, in its unit.
        bias: standard deviation of a constant bias per signal, in its unit (drawn per recording).
        fitted: False for channels used only for timing (touchdown switches).
    """

    name: str
    topic: str
    msgtype: str
    rate_hz: float
    frame_id: str
    signals: tuple[str, ...]
    units: tuple[str, ...]
    noise: tuple[float, ...]
    bias: tuple[float, ...]
    fitted: bool = True

    def __post_init__(self) -> None:
        n = len(self.signals)
        if not (len(self.units) == len(self.noise) == len(self.bias) == n):
            raise DiagnoseError(f"channel {self.name}: signals, units, noise and bias differ in length")


@dataclass(frozen=True)
class RecordingProfile:
    """A set of channels plus the setup topic (rig or mission description, std_msgs/String YAML).

    Attributes:
        name: "drop_rig" or "flight".
        channels: the channels, keyed by their name.
        setup_topic: topic of the one setup message (lander id, slope, planned conditions).
        pre_s: recorded time before touchdown, s; post_s: after touchdown, s.
        scan_threshold: normal-equivalent |Z| above which the whitened box scan alone flags a
            signal group (detect.merge_scan), calibrated per profile on clean recordings with
            scripts/calibrate_scan.py (docs/assumptions.md, "scan-alone threshold per profile");
            inf = the scan only refines what the window score flags.
    """

    name: str
    channels: dict[str, ChannelSpec] = field(default_factory=dict)
    setup_topic: str = "/rig/setup"
    pre_s: float = 0.25
    post_s: float = 1.35
    scan_threshold: float = 49.0

    def by_topic(self) -> dict[str, ChannelSpec]:
        """Topic -> channel."""
        return {c.topic: c for c in self.channels.values()}


_DEG = 3.141592653589793 / 180.0

DROP_RIG = RecordingProfile(
    name="drop_rig",
    setup_topic="/rig/setup",
    channels={
        "pose": ChannelSpec(
            name="pose", topic="/rig/pose", msgtype="geometry_msgs/msg/PoseStamped", rate_hz=500.0,
            frame_id="world",
            signals=("x", "y", "h_m", "theta_x", "theta_y", "theta_z"),
            units=("m", "m", "m", "rad", "rad", "rad"),
            noise=(3e-4, 3e-4, 3e-4, 0.03 * _DEG, 0.03 * _DEG, 0.03 * _DEG),
            bias=(1e-3, 1e-3, 5e-4, 0.02 * _DEG, 0.02 * _DEG, 0.02 * _DEG),
        ),
        "strokes": ChannelSpec(
            name="strokes", topic="/rig/strokes", msgtype=f"{MSGS}/StrutStrokes", rate_hz=1000.0,
            frame_id="rig_daq", signals=STROKE_SIGNALS, units=("m",) * 8,
            noise=(5e-5,) * 8, bias=(1e-4,) * 8,
        ),
        "accel": ChannelSpec(
            name="accel", topic="/rig/accel", msgtype="sensor_msgs/msg/Imu", rate_hz=1000.0,
            frame_id="rig_accel", signals=("f_x", "f_y", "f_z"), units=("m/s^2",) * 3,
            noise=(0.3, 0.3, 0.3), bias=(0.05, 0.05, 0.05),
        ),
    },
)

FLIGHT = RecordingProfile(
    name="flight",
    setup_topic="/lander/setup",
    # 14 clean flight recordings (generate(14, 71, profile=FLIGHT)): the IMU group's max |Z| spreads
    # 17-381 (its 0.05 m/s^2 noise is 6x the rig accelerometer's), leave-one-out 1 of 14 over
    # 1.1 x the others' max: no threshold controls the rate, so the scan alone flags nothing here.
    scan_threshold=float("inf"),
    channels={
        "imu": ChannelSpec(
            name="imu", topic="/lander/imu", msgtype="sensor_msgs/msg/Imu", rate_hz=200.0,
            frame_id="base_link",
            signals=("theta_x", "theta_y", "theta_z", "w_x", "w_y", "w_z", "f_x", "f_y", "f_z"),
            units=("rad",) * 3 + ("rad/s",) * 3 + ("m/s^2",) * 3,
            noise=(0.05 * _DEG,) * 3 + (0.002,) * 3 + (0.05,) * 3,
            bias=(0.05 * _DEG,) * 3 + (0.001,) * 3 + (0.02,) * 3,
        ),
        "touchdown": ChannelSpec(
            name="touchdown", topic="/lander/touchdown", msgtype=f"{MSGS}/TouchdownSensors",
            rate_hz=100.0, frame_id="base_link", signals=("contact_1", "contact_2", "contact_3", "contact_4"),
            units=("1",) * 4, noise=(0.0,) * 4, bias=(0.0,) * 4, fitted=False,
        ),
    },
)

PROFILES: dict[str, RecordingProfile] = {p.name: p for p in (DROP_RIG, FLIGHT)}


def get_profile(name: str) -> RecordingProfile:
    """The profile called ``name``; DiagnoseError naming the known ones otherwise."""
    try:
        return PROFILES[name]
    except KeyError as err:
        raise DiagnoseError(f"unknown recording profile {name!r} (known: {', '.join(PROFILES)})") from err


def profile_from_topics(topics: dict[str, str]) -> RecordingProfile:
    """Guess the profile of a bag from its topics (the setup topic decides, else the channels)."""
    for prof in PROFILES.values():
        if prof.setup_topic in topics:
            return prof
    best, n_best = None, 0
    for prof in PROFILES.values():
        n = sum(1 for c in prof.channels.values() if topics.get(c.topic) == c.msgtype)
        if n > n_best:
            best, n_best = prof, n
    if best is None:
        have = ", ".join(sorted(topics)) or "none"
        raise DiagnoseError(f"the bag follows no recording profile (topics: {have}); see docs/icd.md")
    return best

"""A recording in memory, its signals, and its bag form (through mars_lander_sim.ros.bagio).

A :class:`Recording` holds, per channel, the sample times (s, on the recording's own clock) and
the raw arrays a message carries (pose: position m and quaternion xyzw; strokes: m; accel:
specific force m/s^2 in the sensor frame; ...). :func:`channel_signals` turns raw arrays into the
signals of the profile (docs/icd.md, "Recording profiles"); the simulation's predictions go
through the same function, so sim and real are compared on identical definitions.

The setup message (std_msgs/String holding YAML) carries what a rig log sheet carries: the
profile, the lander's name and mass, the landing plane (alpha_s, beta_s) and the planned
touchdown conditions. Nothing about any hidden effect is ever written to a bag.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mars_lander_sim.ros import bagio
from mars_lander_sim.diagnose.profiles import (
    ChannelSpec, RecordingProfile, get_profile, profile_from_topics,
)
from mars_lander_sim.common.errors import BagError, DiagnoseError
from mars_lander_sim.common.frames import control_angles_from_R

FloatArray = NDArray[np.float64]

#: Raw arrays of each channel kind: name -> (key, width).
RAW_LAYOUT: dict[str, tuple[tuple[str, int], ...]] = {
    "pose": (("pos", 3), ("quat", 4)),
    "strokes": (("stroke", 8),),
    "accel": (("f", 3),),
    "imu": (("quat", 4), ("w", 3), ("f", 3)),
    "touchdown": (("contact", 4),),
}


@dataclass
class ChannelData:
    """Samples of one channel: t (T,) s on the recording clock, raw arrays (T, k) by key."""

    t: FloatArray
    raw: dict[str, FloatArray]

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class Recording:
    """A touchdown recording: profile, setup (dict from the setup YAML), channels by name."""

    profile: RecordingProfile
    setup: dict[str, Any]
    channels: dict[str, ChannelData] = field(default_factory=dict)
    source: str = ""

    def plane(self) -> tuple[float, float]:
        """(alpha_s, beta_s) of the landing plane, rad."""
        terr = self.setup.get("terrain", {})
        return float(np.deg2rad(terr.get("alpha_s_deg", 0.0))), float(np.deg2rad(terr.get("beta_s_deg", 0.0)))

    def signals(self, name: str) -> FloatArray:
        """Signals (T, n_signals) of channel ``name`` (profile order)."""
        return channel_signals(self.profile.channels[name], self.channels[name].raw, self.plane())


def plane_normal(alpha_s: float, beta_s: float) -> FloatArray:
    """Upward unit normal (3,) of the datum plane of slope alpha_s descending towards azimuth beta_s (rad)."""
    return np.array([np.sin(alpha_s) * np.cos(beta_s), np.sin(alpha_s) * np.sin(beta_s), np.cos(alpha_s)])


def channel_signals(spec: ChannelSpec, raw: dict[str, FloatArray], plane: tuple[float, float]) -> FloatArray:
    """Signals (T, n) of a channel from its raw arrays.

    pose: x, y (m, world), H_M = n . p (m, distance of O_m from the plane through the origin),
    theta_X, theta_Y, theta_Z (rad, Section 3.1, unwrapped in time); strokes: the eight strokes
    (m); accel: specific force in the sensor frame (m/s^2); imu: attitude (rad), body rates
    (rad/s), specific force (m/s^2); touchdown: switches as 0/1.
    """
    if spec.name == "pose":
        pos, quat = raw["pos"], raw["quat"]
        h_m = pos @ plane_normal(*plane)
        ang = np.unwrap(control_angles_from_R(Rotation.from_quat(quat).as_matrix()), axis=0)
        return np.column_stack([pos[:, 0], pos[:, 1], h_m, ang])
    if spec.name == "strokes":
        return raw["stroke"]
    if spec.name == "accel":
        return raw["f"]
    if spec.name == "imu":
        ang = np.unwrap(control_angles_from_R(Rotation.from_quat(raw["quat"]).as_matrix()), axis=0)
        return np.column_stack([ang, raw["w"], raw["f"]])
    if spec.name == "touchdown":
        return raw["contact"].astype(float)
    raise DiagnoseError(f"no signal definition for channel {spec.name!r}")


# ---------------------------------------------------------------- bag writing
def _stamp(store: Any, t: float) -> Any:
    ns = int(round(t * 1e9))
    return store.types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _vec3(store: Any, v: FloatArray) -> Any:
    return store.types["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat(store: Any, q: FloatArray) -> Any:
    return store.types["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _encode(store: Any, spec: ChannelSpec, t: float, raw: dict[str, FloatArray], i: int) -> Any:
    header = store.types["std_msgs/msg/Header"](stamp=_stamp(store, t), frame_id=spec.frame_id)
    T = store.types
    no_cov = np.array([-1.0] + [0.0] * 8)
    if spec.name == "pose":
        p = raw["pos"][i]
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=_quat(store, raw["quat"][i]))
        return T["geometry_msgs/msg/PoseStamped"](header=header, pose=pose)
    if spec.name == "strokes":
        return T[spec.msgtype](header=header, stroke=np.asarray(raw["stroke"][i], dtype=np.float64))
    if spec.name == "touchdown":
        return T[spec.msgtype](header=header, contact=np.asarray(raw["contact"][i] > 0.5, dtype=bool))
    zero_cov = np.zeros(9)
    if spec.name == "accel":
        return T["sensor_msgs/msg/Imu"](
            header=header, orientation=_quat(store, np.array([0.0, 0.0, 0.0, 1.0])),
            orientation_covariance=no_cov, angular_velocity=_vec3(store, np.zeros(3)),
            angular_velocity_covariance=no_cov, linear_acceleration=_vec3(store, raw["f"][i]),
            linear_acceleration_covariance=zero_cov)
    if spec.name == "imu":
        return T["sensor_msgs/msg/Imu"](
            header=header, orientation=_quat(store, raw["quat"][i]), orientation_covariance=zero_cov,
            angular_velocity=_vec3(store, raw["w"][i]), angular_velocity_covariance=zero_cov,
            linear_acceleration=_vec3(store, raw["f"][i]), linear_acceleration_covariance=zero_cov)
    raise DiagnoseError(f"no message encoding for channel {spec.name!r}")


def write_bag(rec: Recording, path: str | Path) -> Path:
    """Write ``rec`` as a rosbag2 MCAP bag at ``path`` (must not exist). Log time = stamp."""
    path = Path(path)
    store = bagio.typestore()
    events: list[tuple[int, str, Any]] = []
    setup_msg = store.types["std_msgs/msg/String"](data=yaml.safe_dump(rec.setup, sort_keys=True))
    t0 = min((float(c.t[0]) for c in rec.channels.values() if len(c)), default=0.0)
    events.append((int(round(t0 * 1e9)), rec.profile.setup_topic, setup_msg))
    for name, data in rec.channels.items():
        spec = rec.profile.channels[name]
        for i, t in enumerate(data.t):
            events.append((int(round(float(t) * 1e9)), spec.topic, _encode(store, spec, float(t), data.raw, i)))
    events.sort(key=lambda e: e[0])
    with bagio.BagWriter(path, store=store) as writer:
        writer.add_topic(rec.profile.setup_topic, "std_msgs/msg/String")
        for name in rec.channels:
            spec = rec.profile.channels[name]
            writer.add_topic(spec.topic, spec.msgtype)
        for t_ns, topic, msg in events:
            writer.write(topic, t_ns, msg)
    return path


# ---------------------------------------------------------------- bag reading
def _decode(spec: ChannelSpec, msg: Any) -> dict[str, list[float]]:
    if spec.name == "pose":
        p, q = msg.pose.position, msg.pose.orientation
        return {"pos": [p.x, p.y, p.z], "quat": [q.x, q.y, q.z, q.w]}
    if spec.name == "strokes":
        return {"stroke": list(np.asarray(msg.stroke, dtype=float))}
    if spec.name == "touchdown":
        return {"contact": list(np.asarray(msg.contact, dtype=float))}
    a = msg.linear_acceleration
    if spec.name == "accel":
        return {"f": [a.x, a.y, a.z]}
    q, w = msg.orientation, msg.angular_velocity
    return {"quat": [q.x, q.y, q.z, q.w], "w": [w.x, w.y, w.z], "f": [a.x, a.y, a.z]}


def read_bag(path: str | Path, profile: str | None = None) -> Recording:
    """Read a bag that follows a recording profile, with whichever of its channels it has.

    Raises:
        BagError: the bag is missing, malformed or truncated (from bagio).
        DiagnoseError: it follows no profile, a topic has the wrong type, or it holds none of
            the profile's fitted channels.
    """
    path = Path(path)
    with bagio.BagReader(path) as reader:
        topics = reader.topics
        prof = get_profile(profile) if profile else profile_from_topics(topics)
        by_topic = prof.by_topic()
        for topic, spec in by_topic.items():
            if topic in topics and topics[topic] != spec.msgtype:
                raise DiagnoseError(
                    f"{path}: topic {topic} has type {topics[topic]}, profile {prof.name} expects {spec.msgtype}")
        wanted = [t for t in by_topic if t in topics] + ([prof.setup_topic] if prof.setup_topic in topics else [])
        stamps: dict[str, list[float]] = {t: [] for t in by_topic}
        raws: dict[str, dict[str, list[list[float]]]] = {t: {} for t in by_topic}
        setup: dict[str, Any] = {}
        for topic, _t_ns, msg in reader.messages(wanted):
            if topic == prof.setup_topic:
                try:
                    loaded = yaml.safe_load(msg.data)
                except yaml.YAMLError as err:
                    raise DiagnoseError(f"{path}: the setup message on {topic} is not YAML: {err}") from err
                setup = loaded if isinstance(loaded, dict) else {}
                continue
            spec = by_topic[topic]
            st = msg.header.stamp
            stamps[topic].append(st.sec + st.nanosec * 1e-9)
            for key, vals in _decode(spec, msg).items():
                raws[topic].setdefault(key, []).append(vals)
    rec = Recording(profile=prof, setup=setup, source=str(path))
    for topic, spec in by_topic.items():
        if len(stamps[topic]) < 2:
            continue
        t = np.asarray(stamps[topic])
        order = np.argsort(t, kind="stable")
        rec.channels[spec.name] = ChannelData(
            t=t[order], raw={k: np.asarray(v, dtype=float)[order] for k, v in raws[topic].items()})
    fitted = [c.name for c in prof.channels.values() if c.fitted]
    if not any(n in rec.channels for n in fitted):
        have = ", ".join(sorted(topics)) or "none"
        raise DiagnoseError(
            f"{path}: none of the channels of profile {prof.name} ({', '.join(fitted)}) has data (topics: {have})")
    return rec


def check_bag_readable(path: str | Path) -> None:
    """Raise BagError/DiagnoseError if ``path`` is not a readable profile bag (no decoding of data)."""
    try:
        with bagio.BagReader(path) as reader:
            profile_from_topics(reader.topics)
    except BagError:
        raise

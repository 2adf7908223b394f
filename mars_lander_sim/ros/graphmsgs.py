"""Conversions between the core's arrays and the graph's messages (pure, no rclpy).

One home for the mapping of a lander state onto ``LanderState``, ``sensor_msgs/Imu``,
``geometry_msgs/PoseStamped``, ``PhaseEvent``, ``StabilityObservations`` and back, built as
rosbags message objects. The dynamics node publishes their CDR bytes (rclpy accepts bytes),
an in-process run writes the very same messages to a bag, and :func:`trajectory_from_states`
turns recorded states back into a ``Trajectory`` for ``observations()``. Frames and units:
docs/icd.md (world ENU m, body rad/s, quaternions body->world x, y, z, w).
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from mars_lander_sim.ros import bagio
from mars_lander_sim.common.errors import BagError
from mars_lander_sim.core.protocols import Surface

STATE_TYPE = "mars_lander_msgs/msg/LanderState"
OBS_FIELDS = ("l_min", "h_min", "alpha_e_max", "d_s_max", "a_max", "psi")
EVENT_NAMES = {1: "first contact", 2: "shutdown command", 3: "engine off",
               4: "thrusters window over", 5: "at rest", 6: "aborted"}


def _t(name: str) -> Any:
    return bagio.typestore().types[name]


def to_ns(t_s: float) -> int:
    """Simulation time, s -> integer ns (rounded to the nearest ns)."""
    return int(round(float(t_s) * 1e9))


def time_msg(t_ns: int) -> Any:
    """builtin_interfaces/Time of an integer ns stamp."""
    return _t("builtin_interfaces/msg/Time")(sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def header(t_ns: int, frame_id: str = "world") -> Any:
    """std_msgs/Header with the stamp ``t_ns`` (ns)."""
    return _t("std_msgs/msg/Header")(stamp=time_msg(t_ns), frame_id=frame_id)


def stamp_ns(hdr: Any) -> int:
    """Integer ns of a Header (or of a Time)."""
    st = getattr(hdr, "stamp", hdr)
    return int(st.sec) * 10**9 + int(st.nanosec)


def _vec(name: str, v: np.ndarray) -> Any:
    return _t(name)(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat(q: np.ndarray) -> Any:
    return _t("geometry_msgs/msg/Quaternion")(x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                              w=float(q[3]))


def clock_msg(t_ns: int) -> Any:
    """rosgraph_msgs/Clock at ``t_ns``."""
    return _t("rosgraph_msgs/msg/Clock")(clock=time_msg(t_ns))


def state_msg(t_ns: int, seq: int, s: Mapping[str, np.ndarray], i: int = 0) -> Any:
    """LanderState of sample ``i`` of a snapshot ``s`` (keys and units of ``Trajectory``)."""
    pose = _t("geometry_msgs/msg/Pose")(position=_vec("geometry_msgs/msg/Point", s["pos"][i]),
                                        orientation=_quat(s["quat"][i]))
    twist = _t("geometry_msgs/msg/Twist")(linear=_vec("geometry_msgs/msg/Vector3", s["vel"][i]),
                                          angular=_vec("geometry_msgs/msg/Vector3", s["omega"][i]))
    return _t(STATE_TYPE)(
        header=header(t_ns), sequence=int(seq), pose=pose, twist=twist,
        accel=_vec("geometry_msgs/msg/Vector3", s["accel"][i]),
        strut_stroke=np.asarray(s["stroke"][i], dtype=np.float64).reshape(8),
        buffer_rod_angle=np.asarray(s["alpha_e"][i], dtype=np.float64).reshape(4),
        buffer_rod_shift=np.asarray(s["shift_e"][i], dtype=np.float64).reshape(4),
        footpad_position=[_vec("geometry_msgs/msg/Point", p) for p in s["pad_pos"][i]],
        footpad_force=[_vec("geometry_msgs/msg/Vector3", f) for f in s["pad_force"][i]],
        main_engine_thrust=float(s["engine"][i]),
        applied_thrust=np.asarray(s["thrust"][i], dtype=np.float64).reshape(10),
        phase=int(s["phase"][i]))


def imu_msg(t_ns: int, quat: np.ndarray, omega: np.ndarray, f_body: np.ndarray) -> Any:
    """sensor_msgs/Imu: orientation body->world (xyzw), body rates rad/s, specific force m/s^2.

    Covariances are zero ("known exactly"): the simulation's sensors are ideal.
    """
    zero = np.zeros(9)
    return _t("sensor_msgs/msg/Imu")(
        header=header(t_ns, "base_link"), orientation=_quat(quat), orientation_covariance=zero,
        angular_velocity=_vec("geometry_msgs/msg/Vector3", omega),
        angular_velocity_covariance=zero.copy(),
        linear_acceleration=_vec("geometry_msgs/msg/Vector3", f_body),
        linear_acceleration_covariance=zero.copy())


def pose_msg(t_ns: int, pos: np.ndarray, quat: np.ndarray) -> Any:
    """geometry_msgs/PoseStamped of the body in the world frame (for viewers)."""
    pose = _t("geometry_msgs/msg/Pose")(position=_vec("geometry_msgs/msg/Point", pos),
                                        orientation=_quat(quat))
    return _t("geometry_msgs/msg/PoseStamped")(header=header(t_ns), pose=pose)


def phase_msg(t_ns: int, event: int, description: str = "") -> Any:
    """PhaseEvent ``event`` (1..6, see the message constants) at ``t_ns``."""
    text = description or EVENT_NAMES.get(int(event), "")
    return _t("mars_lander_msgs/msg/PhaseEvent")(header=header(t_ns), event=int(event),
                                                 description=text)


def thrust_msg(t_ns: int, seq: int, thrust: np.ndarray) -> Any:
    """ThrusterCommand (ten thrusts, N, A1, A2, B1..B8) answering the stamp ``t_ns``."""
    return _t("mars_lander_msgs/msg/ThrusterCommand")(
        header=header(t_ns, "base_link"), sequence=int(seq),
        thrust=np.asarray(thrust, dtype=np.float64).reshape(10))


def observations_msg(t_ns: int, obs: Any, i: int = 0) -> Any:
    """StabilityObservations of sample ``i`` of an ``Observations`` (SI units)."""
    vals = {f: float(np.asarray(getattr(obs, f))[i]) for f in OBS_FIELDS}
    return _t("mars_lander_msgs/msg/StabilityObservations")(
        header=header(t_ns), stable=bool(np.asarray(obs.stable)[i]),
        failure_kind=str(np.asarray(obs.failure)[i]), **vals)


def observations_dict(msg: Any) -> dict[str, Any]:
    """Plain dict (six floats, stable, failure) of a StabilityObservations message."""
    out: dict[str, Any] = {f: float(getattr(msg, f)) for f in OBS_FIELDS}
    out["stable"] = bool(msg.stable)
    out["failure"] = str(msg.failure_kind)
    return out


def to_plain(msg: Any) -> Any:
    """A message as nested dicts/lists of Python scalars (compare by value, dump as JSON)."""
    if hasattr(msg, "__dataclass_fields__"):
        return {k: to_plain(getattr(msg, k)) for k in msg.__dataclass_fields__
                if not k.startswith("_") and not k.isupper()}
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, (list, tuple)):
        return [to_plain(v) for v in msg]
    return msg


def new_events(old_phase: int, new_phase: int) -> list[int]:
    """PhaseEvent codes crossed when the phase goes from ``old_phase`` to ``new_phase``."""
    return list(range(int(old_phase) + 1, int(new_phase) + 1))


def trajectory_from_states(states: Sequence[tuple[int, Any]], cfg: Any) -> Any:
    """``Trajectory`` (N = 1) of recorded ``(t_ns, LanderState)`` pairs in time order.

    ``cfg`` (LanderConfig) supplies what a state message does not carry: the geometry
    (nozzle, masses) and the tipping angle. status is TIPPED when the last attitude is tilted
    past ``criteria.tipped_deg`` (the kernel's rule, body z . world z < cos tipped_deg, which
    also stops the run); t_contact is the first instant with phase >= CONTACT (to output_dt).
    """
    if not states:
        raise BagError("no LanderState messages to build a trajectory from")

    def v3(v: Any) -> list[float]:
        return [v.x, v.y, v.z]

    m = [s for _, s in states]
    arr = {
        "pos": [[v3(s.pose.position) for s in m]],
        "quat": [[[s.pose.orientation.x, s.pose.orientation.y, s.pose.orientation.z,
                   s.pose.orientation.w] for s in m]],
        "vel": [[v3(s.twist.linear) for s in m]],
        "omega": [[v3(s.twist.angular) for s in m]],
        "accel": [[v3(s.accel) for s in m]],
        "stroke": [[np.asarray(s.strut_stroke).reshape(4, 2) for s in m]],
        "alpha_e": [[s.buffer_rod_angle for s in m]],
        "shift_e": [[s.buffer_rod_shift for s in m]],
        "pad_pos": [[[v3(p) for p in s.footpad_position] for s in m]],
        "pad_force": [[[v3(f) for f in s.footpad_force] for s in m]],
        "engine": [[s.main_engine_thrust for s in m]],
        "thrust": [[s.applied_thrust for s in m]],
    }
    out = {k: np.asarray(v, dtype=np.float64) for k, v in arr.items()}
    t = np.array([t for t, _ in states], dtype=np.int64)
    phase = np.asarray([[s.phase for s in m]], dtype=np.uint8)
    return _trajectory(out, t, phase, cfg)


def trajectory_from_cdr(states: Sequence[tuple[int, bytes]], cfg: Any, decode: Callable[[bytes], Any]) -> Any:
    """``trajectory_from_states`` of raw ``(t_ns, CDR bytes)`` LanderStates, decoded in bulk.

    States of this project's layout (frame ``world``, cdrpack) are read with one
    ``np.frombuffer`` (10 000 states in about 20 ms instead of about 1 s through rosbags);
    any other bytes go through ``decode`` (e.g. the bag's own rosbags typestore) one by one.
    """
    from mars_lander_sim.ros.cdrpack import packers, state_channels

    if not states:
        raise BagError("no LanderState messages to build a trajectory from")
    arr = packers().state_layout.decode([b for _, b in states])
    if arr is None:
        return trajectory_from_states([(t, decode(b)) for t, b in states], cfg)
    out = {k: np.ascontiguousarray(v) for k, v in state_channels(arr).items()}
    t = np.array([t for t, _ in states], dtype=np.int64)
    return _trajectory(out, t, arr["phase"].astype(np.uint8).reshape(1, -1), cfg)


def _trajectory(out: dict[str, np.ndarray], t_ns: np.ndarray, phase: np.ndarray, cfg: Any) -> Any:
    """The Trajectory (N = 1) of channels ``out`` (1, K, ...) at log times ``t_ns`` (K,)."""
    from mars_lander_sim.core.model.geometry import build_geometry
    from mars_lander_sim.core.trajectory import Trajectory

    t = np.asarray(t_ns, dtype=np.float64) * 1e-9
    touched = np.flatnonzero(phase[0] >= 1)
    q = out["quat"][0, -1]
    cz = 1.0 - 2.0 * (q[0] ** 2 + q[1] ** 2)
    tipped = cz < np.cos(np.deg2rad(cfg.criteria.tipped_deg))
    geo = build_geometry(cfg)
    return Trajectory(
        t=t, phase=phase, **out,
        t_contact=np.array([t[touched[0]] if touched.size else np.inf]),
        status=np.array([2 if tipped else 0]), sites=out["pos"][:, 0, :2].copy(),
        out_of_patch=np.array([False]), nozzle_body=geo.nozzle.copy(),
        nozzle_radius=geo.nozzle_radius, m_body=geo.m_body, m_pad=geo.m_pad)


def description_msg(t_ns: int, surface: Surface, source: str) -> Any:
    """TerrainDescription of a plane or feature terrain (what evaluate needs to rebuild it)."""
    plane = getattr(surface, "plane", surface)
    feats = {k: np.asarray(getattr(surface, k, np.zeros((0, 3))), dtype=float).reshape(-1, 3)
             for k in ("craters", "rocks")}
    bounds = getattr(surface, "bounds", (0.0, 0.0, 0.0, 0.0))  # a field spans (0, l1) x (0, l2)
    meta = getattr(surface, "metadata", None) or {}
    return _t("mars_lander_msgs/msg/TerrainDescription")(
        header=header(t_ns), preset=str(meta.get("preset", "")), seed=int(meta.get("seed", 0)),
        length_x=float(bounds[1] - bounds[0]), length_y=float(bounds[3] - bounds[2]),
        slope_alpha=float(getattr(plane, "alpha_s", 0.0)),
        slope_beta=float(getattr(plane, "beta_s", 0.0)),
        crater_x=feats["craters"][:, 0].copy(), crater_y=feats["craters"][:, 1].copy(),
        crater_d=feats["craters"][:, 2].copy(), rock_x=feats["rocks"][:, 0].copy(),
        rock_y=feats["rocks"][:, 1].copy(), rock_d=feats["rocks"][:, 2].copy(), source=source)


def surface_from_description(msg: Any) -> Any:
    """The Surface a TerrainDescription describes: a plane, or plane + craters + rocks.

    The field spans (0, length_x) x (0, length_y) and its datum plane passes through z = 0 at
    the field centre, as ``mars_lander_terrain.generate`` builds it (a description with zero
    lengths, from the dynamics node's own plane, has its plane through the origin).
    """
    from mars_lander_terrain.surface import PlaneSurface

    lx, ly = float(msg.length_x), float(msg.length_y)
    plane = PlaneSurface(float(msg.slope_alpha), float(msg.slope_beta), 0.0, 0.5 * lx, 0.5 * ly)
    if len(msg.crater_d) == 0 and len(msg.rock_d) == 0:
        return plane
    from mars_lander_terrain.features import FeatureTerrain

    craters = np.column_stack([msg.crater_x, msg.crater_y, msg.crater_d])
    rocks = np.column_stack([msg.rock_x, msg.rock_y, msg.rock_d])
    return FeatureTerrain(plane, craters, rocks, (0.0, lx, 0.0, ly))

"""Fast CDR encoding and decoding of fixed-layout messages with numpy (no rclpy, no rosbags objects).

A message type whose only variable-size fields are strings of known value (``header.frame_id``)
has one byte layout: :class:`FixedLayout` computes it from the typestore's field definitions
with the CDR rules (little-endian, encapsulation header ``00 01 00 00``, each primitive aligned
to its size relative to the end of that header; a string is a uint32 length including the NUL,
its bytes and the NUL), and gives a numpy structured dtype over it. Encoding a batch of K
messages is then a few vectorised assignments into a (K,) array of that dtype, decoding is a
``np.frombuffer``; the bytes equal rosbags' ``serialize_cdr`` byte for byte (rosbags writes
padding as zeros; test/test_graph_cdrpack.py checks both ways).

Used by the dynamics node for the messages of every control period (``/lander/state`` ten per
period, ``/lander/imu``, ``/lander/pose``, ``/clock``) and by the offline evaluation to read a
bag's states in bulk. A bag whose messages do not have this layout (another frame_id, another
recorder's type) is read through rosbags instead (``decode`` returns None).
"""
from __future__ import annotations

import struct
from collections.abc import Mapping
from typing import Any

import numpy as np

from mars_lander_sim.common.errors import BagError

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little-endian, options 0
_PRIM = {"bool": "u1", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "<i2",
         "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8",
         "float32": "<f4", "float64": "<f8"}


class FixedLayout:
    """The CDR layout of ``msgtype`` with the given constant strings (dotted path -> value).

    ``fields``: leaf path -> (byte offset in the whole message, numpy dtype string); ``dtype``:
    a structured dtype with one field per leaf (``itemsize`` = the message length);
    ``template``: the bytes of a message whose numbers are all zero.
    """

    def __init__(self, store: Any, msgtype: str, strings: Mapping[str, str] | None = None) -> None:
        self.msgtype = msgtype
        self.strings = dict(strings or {})
        self.fields: dict[str, tuple[int, str]] = {}
        self._bytes = bytearray(ENCAPSULATION)
        self._walk(store, msgtype, "")
        self.size = len(self._bytes)
        self.template = bytes(self._bytes)
        names = list(self.fields)
        self.dtype = np.dtype({"names": names, "formats": [self.fields[n][1] for n in names],
                               "offsets": [self.fields[n][0] for n in names], "itemsize": self.size})
        self._zero = np.frombuffer(self.template, dtype=np.uint8).copy()

    def _align(self, n: int) -> None:
        pad = (-(len(self._bytes) - 4)) % n
        self._bytes.extend(b"\x00" * pad)

    def _walk(self, store: Any, msgtype: str, prefix: str) -> None:
        try:
            fields = store.fielddefs[msgtype][1]
        except KeyError as err:
            raise BagError(f"unknown message type {msgtype!r}") from err
        for name, (kind, desc) in fields:
            self._node(store, f"{prefix}{name}", int(kind), desc)

    def _node(self, store: Any, path: str, kind: int, desc: Any) -> None:
        if kind == 1:  # BASE
            typ = desc[0]
            if typ == "string":
                if path not in self.strings:
                    raise BagError(f"{self.msgtype}: string field {path} needs a constant value")
                raw = self.strings[path].encode() + b"\x00"
                self._align(4)
                self._bytes.extend(len(raw).to_bytes(4, "little") + raw)
                return
            fmt = _PRIM[typ]
            size = np.dtype(fmt).itemsize
            self._align(size)
            self.fields[path] = (len(self._bytes), fmt)
            self._bytes.extend(b"\x00" * size)
        elif kind == 2:  # NAME: a nested message
            self._walk(store, desc, f"{path}.")
        elif kind == 3:  # ARRAY of fixed length
            (sub_kind, sub_desc), length = desc
            for i in range(int(length)):
                self._node(store, f"{path}[{i}]", int(sub_kind), sub_desc)
        else:
            raise BagError(f"{self.msgtype}: field {path} is a sequence; no fixed layout")

    def run(self, first: str, n: int) -> int:
        """Byte offset of ``n`` contiguous float64 leaves starting at ``first`` (BagError if not)."""
        names = list(self.fields)
        i = names.index(first)
        start = self.fields[first][0]
        for k in range(n):
            off, fmt = self.fields[names[i + k]]
            if fmt != "<f8" or off != start + 8 * k:
                raise BagError(f"{self.msgtype}: {names[i + k]} is not contiguous with {first}")
        return start

    def empty(self, k: int) -> np.ndarray:
        """(k,) array of this dtype filled with the template (strings set, numbers zero)."""
        buf = np.tile(self._zero, k)
        return buf.view(self.dtype)

    def decode(self, blobs: list[bytes]) -> np.ndarray | None:
        """(K,) structured array of K messages, or None when any has another layout.

        A message may carry up to 8 trailing bytes after its last field (DDS pads serialized
        payloads: rclpy hands a recorder e.g. 576 bytes for a 573-byte LanderState); they are
        ignored.
        """
        if not blobs:
            return np.zeros(0, dtype=self.dtype)
        if any(not self.size <= len(b) <= self.size + 8 for b in blobs):
            return None
        buf = b"".join(bytes(b[:self.size]) for b in blobs)
        arr = np.frombuffer(buf, dtype=self.dtype)
        raw = np.frombuffer(buf, dtype=np.uint8).reshape(len(blobs), self.size)
        fixed = self._string_mask()
        want = np.frombuffer(self.template, np.uint8)[fixed]
        if not np.array_equal(raw[:, fixed], np.broadcast_to(want, (len(blobs), want.size))):
            return None
        return arr

    def _string_mask(self) -> np.ndarray:
        """Bytes that belong to no number: encapsulation, string lengths and bytes (padding too
        would be, but rosbags and rclpy may differ there, so padding is not compared)."""
        mask = np.zeros(self.size, dtype=bool)
        mask[:4] = True
        covered = np.zeros(self.size, dtype=bool)
        for off, fmt in self.fields.values():
            covered[off:off + np.dtype(fmt).itemsize] = True
        tmpl = np.frombuffer(self.template, dtype=np.uint8)
        mask |= (~covered) & (tmpl != 0)  # string lengths and characters (non-zero template bytes)
        return mask


#: Trajectory channels in the order of LanderState's 67 contiguous doubles after ``sequence``:
#: pose (position 3, orientation 4), twist (linear 3, angular 3), accel 3, strut_stroke 8,
#: buffer_rod_angle 4, buffer_rod_shift 4, footpad_position 4 x 3, footpad_force 4 x 3,
#: main_engine_thrust 1, applied_thrust 10 (msg_defs/msg/LanderState.msg).
STATE_KEYS = ("pos", "quat", "vel", "omega", "accel", "stroke", "alpha_e", "shift_e", "pad_pos",
              "pad_force", "engine", "thrust")
STATE_DOUBLES = 67
STATE_TYPE = "mars_lander_msgs/msg/LanderState"


class Packers:
    """The fixed layouts of the graph's per-period messages (frame ids of docs/icd.md)."""

    def __init__(self, store: Any) -> None:
        self.state_layout = FixedLayout(store, STATE_TYPE, {"header.frame_id": "world"})
        self.imu_layout = FixedLayout(store, "sensor_msgs/msg/Imu", {"header.frame_id": "base_link"})
        self.pose_layout = FixedLayout(store, "geometry_msgs/msg/PoseStamped", {"header.frame_id": "world"})
        self.clock_layout = FixedLayout(store, "rosgraph_msgs/msg/Clock")
        self.state_block = self.state_layout.run("pose.position.x", STATE_DOUBLES)

    def states(self, t_ns: np.ndarray, seq: np.ndarray, o: Mapping[str, np.ndarray],
               phase: np.ndarray) -> list[bytes]:
        """CDR bytes of K LanderStates: stamps ``t_ns`` (K,) int ns, ``seq`` (K,), channels ``o``
        (each (1, K, ...), units of ``Trajectory``), phase codes (K,)."""
        k = len(t_ns)
        block = np.ascontiguousarray(np.concatenate([np.asarray(o[key][0], dtype="<f8").reshape(k, -1)
                                                     for key in STATE_KEYS], axis=1))
        if block.shape[1] != STATE_DOUBLES:
            raise BagError(f"state channels give {block.shape[1]} numbers per instant, not {STATE_DOUBLES}")
        arr = self.state_layout.empty(k)
        _stamp(arr, t_ns)
        arr["sequence"] = seq
        arr["phase"] = phase
        raw = arr.view(np.uint8).reshape(k, self.state_layout.size)
        raw[:, self.state_block:self.state_block + 8 * STATE_DOUBLES] = block.view(np.uint8).reshape(k, -1)
        return [row.tobytes() for row in raw]

    def imu(self, t_ns: int, quat: np.ndarray, omega: np.ndarray, f_body: np.ndarray) -> bytes:
        """sensor_msgs/Imu as graphmsgs.imu_msg builds it (covariances zero)."""
        arr = self.imu_layout.empty(1)
        _stamp(arr, np.array([t_ns]))
        for name, v in (("orientation", quat), ("angular_velocity", omega), ("linear_acceleration", f_body)):
            for axis, x in zip("xyzw", v):
                arr[f"{name}.{axis}"] = x
        return arr.tobytes()

    def pose(self, t_ns: int, pos: np.ndarray, quat: np.ndarray) -> bytes:
        """geometry_msgs/PoseStamped in ``world`` as graphmsgs.pose_msg builds it."""
        arr = self.pose_layout.empty(1)
        _stamp(arr, np.array([t_ns]))
        for name, v in (("pose.position", pos), ("pose.orientation", quat)):
            for axis, x in zip("xyzw", v):
                arr[f"{name}.{axis}"] = x
        return arr.tobytes()

    def clock(self, t_ns: int) -> bytes:
        """rosgraph_msgs/Clock at ``t_ns``."""
        arr = self.clock_layout.empty(1)
        arr["clock.sec"], arr["clock.nanosec"] = t_ns // 10**9, t_ns % 10**9
        return arr.tobytes()


_PACKERS: dict[int, Packers] = {}


def packers(store: Any = None) -> Packers:
    """The Packers of ``store`` (default: bagio's Jazzy + mars_lander_msgs typestore), cached."""
    if store is None:
        from mars_lander_sim.ros import bagio

        store = bagio.typestore()
    if id(store) not in _PACKERS:
        _PACKERS[id(store)] = Packers(store)
    return _PACKERS[id(store)]


def _stamp(arr: np.ndarray, t_ns: np.ndarray) -> None:
    t = np.asarray(t_ns, dtype=np.int64)
    arr["header.stamp.sec"] = t // 10**9
    arr["header.stamp.nanosec"] = t % 10**9


def state_channels(arr: np.ndarray) -> dict[str, np.ndarray]:
    """Trajectory channels (1, K, ...) of decoded LanderStates (inverse of ``Packers.states``)."""
    k = len(arr)
    fields = arr.dtype.fields
    if fields is None or "pose.position.x" not in fields:
        raise BagError("not an array of decoded LanderStates")
    off = int(fields["pose.position.x"][1])
    raw = np.ascontiguousarray(arr).view(np.uint8).reshape(k, arr.dtype.itemsize)
    block = np.ascontiguousarray(raw[:, off:off + 8 * STATE_DOUBLES]).view("<f8").astype(np.float64)
    shapes = {"pos": (3,), "quat": (4,), "vel": (3,), "omega": (3,), "accel": (3,), "stroke": (4, 2),
              "alpha_e": (4,), "shift_e": (4,), "pad_pos": (4, 3), "pad_force": (4, 3), "engine": (),
              "thrust": (10,)}
    out: dict[str, np.ndarray] = {}
    col = 0
    for key in STATE_KEYS:
        n = int(np.prod(shapes[key], dtype=int))
        out[key] = block[:, col:col + n].reshape(1, k, *shapes[key])
        col += n
    return out


# --- messages of a variable frame_id, field by field (the lockstep's hot path, no rclpy objects) ---

_ENDIAN = {0: ">", 1: "<"}  # encapsulation byte 1: 0 CDR big-endian, 1 CDR little-endian (options 0)


def _header(data: bytes | memoryview) -> tuple[str, int, int] | None:
    """(struct byte order, stamp ns, offset of the first byte after ``header.frame_id``) of a
    CDR message that starts with a std_msgs/Header, or None if ``data`` is not plain CDR."""
    if len(data) < 16 or data[0] != 0 or data[1] not in _ENDIAN:
        return None
    order = _ENDIAN[data[1]]
    sec, nsec, n = struct.unpack_from(order + "iII", data, 4)
    if nsec >= 10**9 or 16 + n > len(data):
        return None
    return order, sec * 10**9 + nsec, 16 + n


def _aligned(off: int, size: int) -> int:
    """``off`` (absolute) rounded up to a multiple of ``size`` relative to the encapsulation."""
    return off + (-(off - 4)) % size


def decode_imu(data: bytes | memoryview) -> tuple[int, tuple[float, ...], tuple[float, ...]] | None:
    """(stamp ns, orientation (x, y, z, w), angular_velocity (x, y, z) rad/s) of a CDR
    sensor_msgs/Imu with any frame_id and either byte order; None if not plain CDR."""
    head = _header(data)
    if head is None:
        return None
    order, t_ns, off = head
    off = _aligned(off, 8)
    if off + 8 * 16 > len(data):  # orientation 4 + covariance 9 + angular_velocity 3
        return None
    vals = struct.unpack_from(order + "16d", data, off)
    return t_ns, vals[0:4], vals[13:16]


def decode_thrust_command(data: bytes | memoryview) -> tuple[int, int, np.ndarray] | None:
    """(stamp ns, sequence, thrust (10,) N) of a CDR mars_lander_msgs/ThrusterCommand with any
    frame_id and either byte order; None if not plain CDR."""
    head = _header(data)
    if head is None:
        return None
    order, t_ns, off = head
    off = _aligned(off, 8)
    if off + 8 * 11 > len(data):
        return None
    (seq,) = struct.unpack_from(order + "Q", data, off)
    thrust = np.frombuffer(data, dtype=order + "f8", count=10, offset=off + 8).astype(np.float64)
    return t_ns, int(seq), thrust


_CMD = struct.Struct("<4siII10s2xQ10d")  # ThrusterCommand with frame_id "base_link" (docs/icd.md 3)


def encode_thrust_command(sec: int, nanosec: int, sequence: int, thrust: Any) -> bytes:
    """CDR bytes of a ThrusterCommand stamped (sec, nanosec), frame_id ``base_link`` (what
    rclpy would send for the same message, padding zero)."""
    return _CMD.pack(ENCAPSULATION, sec, nanosec, 10, b"base_link\x00", sequence, *map(float, thrust))

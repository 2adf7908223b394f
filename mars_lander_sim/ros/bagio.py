"""The one module for rosbag2 / MCAP bag I/O (no rclpy).

Bags are rosbag2 version 9 directories (``metadata.yaml`` plus one ``.mcap`` file) written
with `rosbags` against the ROS 2 Jazzy typestore (``Stores.ROS2_JAZZY``, never ``LATEST``,
which is Kilted). The custom types of ``mars_lander_msgs`` are registered from the
``msg_defs/msg/*.msg`` and ``msg_defs/srv/*.srv`` texts (or from the installed
``share/mars_lander_msgs``), and every connection embeds its full message definition as an
MCAP schema (encoding ``ros2msg``), so a bag decodes in rosbags, in the `mcap` library and in
Foxglove without this project installed. Log times are integer nanoseconds of simulation time.

Reading never writes: the input bag is opened read-only and left untouched.
"""

from __future__ import annotations

import functools
import os
import struct
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import ReaderError, StoragePlugin, Writer, WriterError
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from mars_lander_sim.common.errors import BagError
from mars_lander_sim.common.paths import SOURCE_ROOT

MSGS_PACKAGE = "mars_lander_msgs"
MCAP_MAGIC = b"\x89MCAP0\r\n"

#: Default graph topics and their types (docs/icd.md).
TOPIC_TYPES: dict[str, str] = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/lander/imu": "sensor_msgs/msg/Imu",
    "/lander/state": f"{MSGS_PACKAGE}/msg/LanderState",
    "/lander/phase": f"{MSGS_PACKAGE}/msg/PhaseEvent",
    "/lander/pose": "geometry_msgs/msg/PoseStamped",
    "/lander/observations": f"{MSGS_PACKAGE}/msg/StabilityObservations",
    "/gnc/thrust_cmd": f"{MSGS_PACKAGE}/msg/ThrusterCommand",
    "/terrain/description": f"{MSGS_PACKAGE}/msg/TerrainDescription",
}

_STAMP_TYPES = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


def msg_defs_dir() -> Path:
    """Directory holding ``msg/`` and ``srv/`` of mars_lander_msgs.

    Looked up in order: ``$MARS_LANDER_MSG_DEFS``, the source tree (``<repo>/msg_defs``), then
    ``<prefix>/share/mars_lander_msgs`` for each prefix of ``$AMENT_PREFIX_PATH``.
    """
    candidates: list[Path] = []
    if env := os.environ.get("MARS_LANDER_MSG_DEFS"):
        candidates.append(Path(env))
    candidates.append(SOURCE_ROOT / "msg_defs")
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / "share" / MSGS_PACKAGE)
    for cand in candidates:
        if (cand / "msg").is_dir():
            return cand
    msg = f"cannot find the {MSGS_PACKAGE} definitions (looked in {', '.join(map(str, candidates))})"
    raise BagError(msg)


def custom_types(defs: Path | None = None) -> dict[str, Any]:
    """Parse every ``msg/*.msg`` and ``srv/*.srv`` of mars_lander_msgs into rosbags type defs.

    A service ``X.srv`` gives the two types ``mars_lander_msgs/srv/X_Request`` and ``X_Response``.
    """
    root = defs if defs is not None else msg_defs_dir()
    types: dict[str, Any] = {}
    try:
        for path in sorted((root / "msg").glob("*.msg")):
            types.update(get_types_from_msg(path.read_text(), f"{MSGS_PACKAGE}/msg/{path.stem}"))
        for path in sorted((root / "srv").glob("*.srv")):
            request, _, response = _split_srv(path.read_text())
            for part, text in (("Request", request), ("Response", response)):
                name = f"{MSGS_PACKAGE}/srv/{path.stem}_{part}"
                # rosbags would file it under .../srv/msg/...; keep the rosidl name.
                parsed = get_types_from_msg(text, name)
                types.update({k.replace("/srv/msg/", "/srv/"): v for k, v in parsed.items()})
    except TypesysError as err:
        raise BagError(f"bad message definition under {root}: {err}") from err
    return types


def _split_srv(text: str) -> tuple[str, str, str]:
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.strip() == "---":
            return "\n".join(lines[:i]) + "\n", "---", "\n".join(lines[i + 1 :]) + "\n"
    raise BagError("service definition without a '---' separator")


@functools.lru_cache(maxsize=4)
def typestore(defs: Path | None = None) -> Typestore:
    """The Jazzy typestore with mars_lander_msgs registered (cached per definitions dir)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(custom_types(defs))
    return store


def starts_with_stamp(msgtype: str, store: Typestore | None = None) -> bool:
    """True when the first field of ``msgtype`` is a ``std_msgs/Header`` or a ``Time``.

    For such types the log time can be read from the raw CDR bytes (:func:`cdr_stamp_ns`).
    """
    store = store or typestore()
    try:
        fields = store.fielddefs[msgtype][1]
    except KeyError as err:
        raise BagError(f"unknown message type {msgtype!r}") from err
    return bool(fields) and fields[0][1][1] in _STAMP_TYPES


def cdr_stamp_ns(data: bytes | memoryview) -> int:
    """Stamp (int ns) of a CDR message whose first field is a Header or a Time.

    CDR layout: 4 bytes of encapsulation header, then int32 sec and uint32 nanosec.
    """
    if len(data) < 12:
        raise BagError(f"CDR message of {len(data)} bytes is too short to hold a stamp")
    little = data[1] == 1
    sec, nsec = struct.unpack("<iI" if little else ">iI", bytes(data[4:12]))
    return sec * 1_000_000_000 + nsec


class BagWriter:
    """Write a rosbag2 v9 MCAP bag; use as a context manager (the bag is closed on exit).

    Args:
        path: bag directory to create (must not exist).
        store: typestore (default: Jazzy + mars_lander_msgs).
    """

    def __init__(self, path: str | Path, *, store: Typestore | None = None) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"bag path {self.path} exists already; not overwriting")
        self.store = store or typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        try:
            self._writer.open()
        except (WriterError, OSError) as err:
            raise BagError(f"cannot create bag {self.path}: {err}") from err
        self._conns: dict[str, Any] = {}
        self._types: dict[str, str] = {}
        self.closed = False

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Declare ``topic`` with ``msgtype`` (idempotent; a second, different type is refused)."""
        if topic in self._types:
            if self._types[topic] != msgtype:
                raise BagError(f"topic {topic} already has type {self._types[topic]}, not {msgtype}")
            return
        if msgtype not in self.store.fielddefs:
            raise BagError(f"unknown message type {msgtype!r} for topic {topic}")
        self._conns[topic] = self._writer.add_connection(topic, msgtype, typestore=self.store)
        self._types[topic] = msgtype

    def set_custom_data(self, key: str, value: str) -> None:
        """Store a string in metadata.yaml ``custom_data`` (e.g. the run's lander config)."""
        try:
            self._writer.set_custom_data(str(key), str(value))
        except WriterError as err:
            raise BagError(f"bag {self.path}: bad custom data {key!r}: {err}") from err

    def write_raw(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """Store CDR bytes as received (e.g. from an rclpy ``raw=True`` subscription)."""
        if topic not in self._conns:
            raise BagError(f"topic {topic} was not added to the bag")
        if not isinstance(t_ns, int):
            raise BagError(f"log time must be integer ns, got {type(t_ns).__name__}")
        self._writer.write(self._conns[topic], t_ns, bytes(data))

    def write(self, topic: str, t_ns: int, msg: object) -> None:
        """Serialise a rosbags message object to CDR and store it (topic added if new)."""
        msgtype = type(msg).__msgtype__  # type: ignore[attr-defined]
        self.add_topic(topic, msgtype)
        self.write_raw(topic, t_ns, self.store.serialize_cdr(msg, msgtype))

    def close(self) -> None:
        """Write the MCAP summary, footer and metadata.yaml (idempotent)."""
        if not self.closed:
            self.closed = True
            self._writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _mcap_files(path: Path) -> tuple[Path, list[Path]]:
    """Resolve ``path`` (a bag directory, or an .mcap file) to (reader path, mcap files)."""
    if not path.exists():
        raise BagError(f"bag not found: {path}")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"not a rosbag2 bag: {path} is neither a bag directory nor an .mcap file")
        if (path.parent / "metadata.yaml").is_file():
            return path.parent, [path]
        return path, [path]
    if not (path / "metadata.yaml").is_file():
        raise BagError(f"not a rosbag2 bag: {path} has no metadata.yaml")
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(f"not an MCAP bag: {path} holds no .mcap file")
    return path, files


def _check_mcap(file: Path) -> None:
    size = file.stat().st_size
    with file.open("rb") as fh:
        head = fh.read(len(MCAP_MAGIC))
        fh.seek(max(0, size - len(MCAP_MAGIC)))
        tail = fh.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise BagError(f"not an MCAP file: {file} does not start with the MCAP magic")
    if size < 2 * len(MCAP_MAGIC) or tail != MCAP_MAGIC:
        raise BagError(
            f"truncated bag: {file} ({size} bytes) has no MCAP footer (the recorder did not close it)"
        )


class BagReader:
    """Read a bag written by any rosbag2 MCAP recorder; decode with the bag's own schemas.

    Args:
        path: the bag directory (or its .mcap file).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        target, files = _mcap_files(self.path)
        for file in files:
            _check_mcap(file)
        self._reader = AnyReader([target], default_typestore=typestore())
        try:
            self._reader.open()
        except (AnyReaderError, ReaderError, TypesysError, OSError, ValueError) as err:
            raise BagError(f"cannot read bag {self.path}: {err}") from err

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> message type of every connection."""
        return {c.topic: c.msgtype for c in self._reader.connections}

    @property
    def counts(self) -> dict[str, int]:
        """Topic -> number of messages."""
        out: dict[str, int] = {}
        for c in self._reader.connections:
            out[c.topic] = out.get(c.topic, 0) + c.msgcount
        return out

    @property
    def custom_data(self) -> dict[str, str]:
        """metadata.yaml ``custom_data`` of the bag (empty if none)."""
        out: dict[str, str] = {}
        for rd in getattr(self._reader, "readers", []):
            meta = getattr(getattr(rd, "storage", None), "metadata", None)
            out.update(getattr(meta, "custom", None) or {})
        return out

    def require(self, topic: str, msgtype: str | None = None) -> None:
        """Raise BagError unless ``topic`` exists (with ``msgtype``) and holds messages."""
        topics = self.topics
        if topic not in topics or self.counts.get(topic, 0) == 0:
            have = ", ".join(sorted(topics)) or "none"
            raise BagError(f"bag {self.path} has no messages on {topic} (topics: {have})")
        if msgtype is not None and topics[topic] != msgtype:
            raise BagError(f"bag {self.path}: topic {topic} has type {topics[topic]}, expected {msgtype}")

    def raw_messages(
        self, topics: Iterable[str] | None = None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        """Yield (topic, msgtype, t_ns, CDR bytes) in log-time order."""
        wanted = None if topics is None else set(topics)
        conns = [c for c in self._reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        try:
            for conn, t_ns, data in self._reader.messages(connections=conns):
                yield conn.topic, conn.msgtype, int(t_ns), data
        except (ReaderError, AnyReaderError, OSError, ValueError, struct.error) as err:
            raise BagError(f"bag {self.path} is corrupt: {err}") from err

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield (topic, t_ns, decoded message) in log-time order."""
        for topic, msgtype, t_ns, data in self.raw_messages(topics):
            try:
                msg = self._reader.typestore.deserialize_cdr(data, msgtype)
            except (SerdeError, TypesysError, ValueError, struct.error) as err:
                raise BagError(f"bag {self.path}: cannot decode a {msgtype} on {topic}: {err}") from err
            yield topic, t_ns, msg

    def close(self) -> None:
        """Close the underlying files."""
        self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> list[tuple[str, int, Any]]:
    """All (topic, t_ns, msg) of a bag, in log-time order."""
    with BagReader(path) as reader:
        return list(reader.messages(topics))


STATE_TOPIC = "/lander/state"
OBS_TOPIC = "/lander/observations"


def load_states(path: str | Path, topic: str = STATE_TOPIC) -> list[tuple[int, Any]]:
    """(t_ns, LanderState) pairs of ``topic``, in time order; BagError if absent or mistyped."""
    with BagReader(path) as reader:
        reader.require(topic, TOPIC_TYPES[STATE_TOPIC])
        return [(t_ns, msg) for _, t_ns, msg in reader.messages([topic])]

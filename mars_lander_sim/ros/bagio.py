"""The one module for rosbag2 / MCAP bag I/O (no rclpy).

Bags are rosbag2 version 9 directories (``metadata.yaml`` plus one ``.mcap`` file) written
with `rosbags` against the ROS 2 Jazzy typestore (``Stores.ROS2_JAZZY``, never ``LATEST``,
which is Kilted). The custom types of ``mars_lander_msgs`` are registered from the
``msg_defs/msg/*.msg`` and ``msg_defs/srv/*.srv`` texts (or from the installed
``share/mars_lander_msgs``), and every connection embeds its full message definition as an
MCAP schema (encoding ``ros2msg``), so a bag decodes in rosbags, in the `mcap` library and in
Foxglove without this project installed. Log times are integer nanoseconds of simulation time.

Reading never writes: the input bag is opened read-only and left untouched.

Integrity: `BagWriter.close` re-encodes the ``.mcap`` with the `mcap` library so that every
chunk (64 KiB of records) carries the CRC-32 of its data, the DataEnd record the CRC of the
whole data section and the footer the CRC of the summary. `BagReader` checks all three before
reading (:func:`verify_mcap`): a bag with flipped bytes is refused with a BagError naming the
file and the chunk (its number and log-time range). Bags whose writer stored no CRCs (zero,
"not computed" in the MCAP spec) are read unverified; ``BagReader.integrity`` says which.
The embedded schema of every ``mars_lander_msgs`` connection must have the fields of the
installed definition: a bag recorded with an older message layout is refused naming the field.
"""

from __future__ import annotations

import functools
import os
import struct
import zlib
from dataclasses import dataclass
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
from mars_lander_sim.common import paths

MSGS_PACKAGE = "mars_lander_msgs"
MCAP_MAGIC = b"\x89MCAP0\r\n"
#: bytes of records per MCAP chunk written (each chunk has its own CRC; smaller chunks locate
#: damage more finely, larger ones cost less index)
CHUNK_BYTES = 64 * 1024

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

#: Topics with exactly one message per control instant (docs/icd.md 9). The dynamics node sends
#: the first instant's sensor messages again while no GNC has answered them (the GNC's reader or
#: writer can match ours a moment after ours matched it: a message sent before is lost), and a GNC
#: answers each copy; a message on one of these topics stamped as the previous one on its topic is
#: such a repeat, and the recorder keeps the first.
ONE_PER_INSTANT: frozenset[str] = frozenset({"/clock", "/lander/imu", "/lander/pose", "/gnc/thrust_cmd"})

_STAMP_TYPES = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


def msg_defs_dir() -> Path:
    """Directory holding ``msg/`` and ``srv/`` of mars_lander_msgs (`common.paths.msg_defs_dir`)."""
    found = paths.msg_defs_dir()
    if found is None:
        looked = ", ".join(map(str, paths.msg_defs_candidates()))
        raise BagError(f"cannot find the {MSGS_PACKAGE} definitions (looked in {looked})")
    return found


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
        """Write the MCAP summary, footer and metadata.yaml, then add the CRCs (idempotent)."""
        if not self.closed:
            self.closed = True
            self._writer.close()
            for file in sorted(self.path.glob("*.mcap")):
                add_crcs(file)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def add_crcs(file: Path, chunk_bytes: int = CHUNK_BYTES) -> None:
    """Rewrite an MCAP file (in place, atomically) with chunk, data-section and summary CRCs.

    Every record is kept: header profile, schemas, channels (with their metadata, e.g. the
    offered QoS), messages (log and publish time, sequence) and metadata records; chunks are
    uncompressed, ``chunk_bytes`` long. The `mcap` library computes the CRC-32 values.
    """
    from mcap.records import Channel, Header, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer as McapFileWriter

    tmp = file.with_name(file.name + ".crc-tmp")
    try:
        with file.open("rb") as src, tmp.open("xb") as dst:
            out = McapFileWriter(dst, chunk_size=chunk_bytes, compression=CompressionType.NONE,
                                 enable_crcs=True, enable_data_crcs=True)
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}
            started = False
            for rec in StreamReader(src, validate_crcs=True).records:
                if isinstance(rec, Header):
                    out.start(profile=rec.profile, library=rec.library)
                    started = True
                elif isinstance(rec, Schema) and rec.id not in schema_ids:
                    schema_ids[rec.id] = out.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel) and rec.id not in channel_ids:
                    channel_ids[rec.id] = out.register_channel(rec.topic, rec.message_encoding,
                                                               schema_ids.get(rec.schema_id, 0), rec.metadata)
                elif isinstance(rec, Message):
                    out.add_message(channel_ids[rec.channel_id], rec.log_time, rec.data, rec.publish_time,
                                    rec.sequence)
                elif isinstance(rec, Metadata):
                    out.add_metadata(rec.name, rec.metadata)
            if not started:
                raise BagError(f"cannot add CRCs to {file}: no MCAP header")
            out.finish()
        os.replace(tmp, file)
    except (OSError, ValueError, KeyError) as err:
        raise BagError(f"cannot add CRCs to {file}: {err}") from err
    finally:
        tmp.unlink(missing_ok=True)


@dataclass(frozen=True)
class Integrity:
    """What `verify_mcap` checked in one file."""

    file: Path
    chunks: int            # chunks in the file
    chunks_with_crc: int   # of which carry a CRC (all were verified)
    data_crc: bool         # the data section CRC was present and verified
    summary_crc: bool      # the summary CRC was present and verified

    @property
    def verified(self) -> bool:
        """True when every chunk and both section CRCs were present and matched."""
        return self.chunks_with_crc == self.chunks and self.data_crc and self.summary_crc


_FOOTER_LEN = 1 + 8 + 8 + 8 + 4      # opcode, length, summary_start, summary_offset_start, crc
_DATA_END_LEN = 1 + 8 + 4            # opcode, length, data_section_crc


def _crc_of(fh: Any, start: int, end: int, crc: int = 0) -> int:
    fh.seek(start)
    left = end - start
    while left > 0:
        block = fh.read(min(left, 1 << 20))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        left -= len(block)
    return crc


def verify_mcap(file: Path) -> Integrity:
    """Check the CRCs of an MCAP file; BagError naming the file (and the chunk) on a mismatch.

    Checked: each chunk's CRC-32 of its records (MCAP Chunk.uncompressed_crc), the data
    section CRC (DataEnd) and the summary CRC (Footer). A zero CRC means "not computed" and is
    skipped. Also refused: record lengths running past the end of the file.
    """
    from mcap.exceptions import McapError
    from mcap.records import Chunk, DataEnd
    from mcap.stream_reader import StreamReader, get_chunk_data_stream

    size = file.stat().st_size
    with file.open("rb") as fh:
        fh.seek(size - len(MCAP_MAGIC) - _FOOTER_LEN)
        footer = fh.read(_FOOTER_LEN)
        if footer[0] != 0x02:
            raise BagError(f"corrupt bag: {file} has no MCAP footer record before the closing magic")
        summary_start, summary_offset_start, summary_crc = struct.unpack("<QQI", footer[9:])
        footer_pos = size - len(MCAP_MAGIC) - _FOOTER_LEN
        if summary_start > footer_pos or summary_offset_start > footer_pos:
            raise BagError(f"corrupt bag: {file}: the footer points past the end of the file")
        chunks = with_crc = 0
        data_crc_ok = False
        fh.seek(0)
        reader = StreamReader(fh, emit_chunks=True, record_size_limit=size)
        try:
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    chunks += 1
                    if rec.uncompressed_crc:
                        with_crc += 1
                        stream, _length = get_chunk_data_stream(rec, validate_crc=False)
                        raw = stream.read(rec.uncompressed_size)
                        if zlib.crc32(raw) != rec.uncompressed_crc or len(raw) != rec.uncompressed_size:
                            raise BagError(
                                f"corrupt bag: {file}: chunk {chunks} (log time {rec.message_start_time * 1e-9:.3f}"
                                f" .. {rec.message_end_time * 1e-9:.3f} s) fails its CRC check")
                elif isinstance(rec, DataEnd):
                    if rec.data_section_crc:
                        end = fh.tell() - _DATA_END_LEN
                        if _crc_of(fh, 0, end) != rec.data_section_crc:
                            where = f" after chunk {chunks}" if chunks else ""
                            raise BagError(f"corrupt bag: {file}: the data section{where} fails its CRC check "
                                           "(the chunk records are intact: an index record is damaged)")
                        fh.seek(end + _DATA_END_LEN)
                        data_crc_ok = True
                    break
        except BagError:
            raise
        except (McapError, ValueError, struct.error, EOFError, OSError, UnicodeDecodeError) as err:
            where = f" in or after chunk {chunks}" if chunks else ""
            raise BagError(f"corrupt bag: {file}: unreadable record{where} ({type(err).__name__}: {err})") from err
        summary_ok = False
        if summary_crc and summary_start:
            got = _crc_of(fh, summary_start, footer_pos + 1 + 8 + 16)
            if got != summary_crc:
                raise BagError(f"corrupt bag: {file}: the summary section (bytes {summary_start}-{footer_pos}) "
                               f"fails its CRC check")
            summary_ok = True
    return Integrity(file, chunks, with_crc, data_crc_ok, summary_ok)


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
        self.integrity = [verify_mcap(file) for file in files]
        self._reader = AnyReader([target], default_typestore=typestore())
        try:
            self._reader.open()
        except (AnyReaderError, ReaderError, TypesysError, OSError, ValueError, KeyError, struct.error) as err:
            raise BagError(f"cannot read bag {self.path}: {err}") from err
        self._check_schemas()

    def _check_schemas(self) -> None:
        """Refuse connections of our own types whose recorded layout differs from the installed one."""
        ours = typestore()
        theirs = self._reader.typestore
        for conn in self._reader.connections:
            name = conn.msgtype
            if not name.startswith(f"{MSGS_PACKAGE}/") or name not in ours.fielddefs:
                continue
            want = [f[0] for f in ours.fielddefs[name][1]]
            have = [f[0] for f in theirs.fielddefs.get(name, ((), ()))[1]]
            if want != have:
                missing = [f for f in want if f not in have]
                extra = [f for f in have if f not in want]
                what = (f"no field '{missing[0]}'" if missing else f"an unknown field '{extra[0]}'" if extra
                        else "its fields in another order")
                raise BagError(f"bag {self.path}: {conn.topic} was recorded with another {name} layout ({what}; "
                               f"recorded fields: {', '.join(have) or 'none'}); re-record it with this version")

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

    def decoder(self, msgtype: str) -> Any:
        """A function CDR bytes -> ``msgtype`` message, with the bag's own schemas (BagError)."""
        def decode(data: bytes) -> Any:
            try:
                return self._reader.typestore.deserialize_cdr(data, msgtype)
            except (SerdeError, TypesysError, ValueError, struct.error) as err:
                raise BagError(f"bag {self.path}: cannot decode a {msgtype}: {err}") from err
        return decode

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

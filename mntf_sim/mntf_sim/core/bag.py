"""rosbag2-compatible MCAP bags: a crash-tolerant writer and a reader for any rosbag2 bag.

Writing uses rosbags' rosbag2 writer (metadata.yaml, offered QoS per topic, message
definitions embedded in the MCAP schemas). A recording goes to ``BAG.recording/`` and is
renamed to ``BAG/`` when it closes, so a complete-looking bag is always complete; the open
chunk is closed and flushed to disk every ``flush_period`` seconds, so a killed recorder leaves
``BAG.recording/`` readable up to the last flushed chunk.

Reading takes a rosbag2 directory (metadata.yaml + storage, sqlite3 or MCAP, as written by
``ros2 bag record`` or by this module), a bare ``.mcap`` file, or an unfinished recording (an
MCAP without summary, read record by record up to its last complete chunk, streamed in
receive-time order within ``REORDER_WINDOW_NS``). A directory whose
metadata.yaml survived but whose MCAP was cut (a full disk, a copy stopped half-way) is read
the same way, record by record. Every failure is a :class:`BagError` that names the file and
the problem.

Any MCAP writer's output plays: rosbags reads a rosbag2 directory, but yields nothing for a
channel without a schema (schema id 0, which the MCAP format allows and some writers use), so
the MCAP files' summaries are looked at first and such a bag is read with the mcap library,
the reference reader, with the types from metadata.yaml. Whichever reads it, a topic that
yields fewer messages than the bag's metadata or index counts ends the iteration with a
BagError naming the topic, never a silent short playback. Files named by metadata.yaml must lie
inside the bag directory.

A new recording never deletes anything: an unfinished ``BAG.recording/`` left by a crashed
recorder (still playable) is renamed aside to ``BAG.recording.stale-<time>/``.
"""

from __future__ import annotations

import heapq
import os
import struct
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.interfaces import ConnectionExtRosbag2, Qos
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from mntf_common.core.files import move_aside
from mntf_sim.errors import BagError

RECORDING_SUFFIX = ".recording"
# [ns] how far out of receive order a message in an MCAP without index may be and still be
# played in order (record by record, a window of messages in memory, not the whole bag).
REORDER_WINDOW_NS = 5 * 10**9


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str  # e.g. sensor_msgs/msg/PointCloud2
    count: int
    qos: tuple[Qos, ...]  # offered QoS of the recorded publishers


@dataclass(frozen=True)
class BagInfo:
    """What ``ros2 bag info`` shows."""

    path: Path
    files: tuple[Path, ...]
    size: int  # [bytes] all storage files
    storage: str  # mcap or sqlite3
    ros_distro: str
    start: int  # [ns] first message's receive time
    end: int  # [ns] last message's receive time
    message_count: int
    topics: tuple[TopicInfo, ...]
    reader: str  # "rosbags", "mcap" (the mcap library) or "recovery" (record by record)


def _size(n: int) -> str:
    if n < 1024:
        return f"{n} B"
    value, unit = n / 1024, "KiB"
    for bigger in ("MiB", "GiB"):
        if value < 1024:
            break
        value, unit = value / 1024, bigger
    return f"{value:.1f} {unit}"


def _stamp(ns: int) -> str:
    t = time.strftime("%b %e %Y %H:%M:%S", time.gmtime(ns // 1_000_000_000))
    return f"{t}.{ns % 1_000_000_000:09d} ({ns // 1_000_000_000}.{ns % 1_000_000_000:09d})"


def _qos(q: Qos) -> str:
    history = f"{q.history.name.lower()} {q.depth}" if q.history.name == "KEEP_LAST" else q.history.name.lower()
    return f"{q.reliability.name.lower()}, {q.durability.name.lower()}, {history}"


def format_info(info: BagInfo) -> str:
    """``ros2 bag info``'s layout (times in UTC), plus each topic's offered QoS and the reader."""
    pad = " " * 19
    lines = [
        f"Files:             {(',' + chr(10) + pad).join(f.name for f in info.files)}",
        f"Bag size:          {_size(info.size)}",
        f"Storage id:        {info.storage}",
        f"ROS Distro:        {info.ros_distro or 'unknown'}",
        f"Duration:          {(info.end - info.start) / 1e9:.9f}s",
        f"Start:             {_stamp(info.start)}",
        f"End:               {_stamp(info.end)}",
        f"Messages:          {info.message_count}",
    ]
    for i, t in enumerate(info.topics):
        head = "Topic information: " if i == 0 else pad
        lines.append(f"{head}Topic: {t.name} | Type: {t.msgtype} | Count: {t.count} | Serialization Format: cdr")
        for q in t.qos:
            lines.append(f"{pad}  QoS: {_qos(q)}")
    lines.append(f"Read with:         {info.reader}")
    return "\n".join(lines)


@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str
    timestamp: int  # [ns] receive time as recorded
    data: bytes  # CDR-serialised message


def typestore_with(msg_dirs: Sequence[Path] = ()) -> Typestore:
    """Jazzy's standard types plus every ``*.msg`` found in ``msg_dirs`` (share/<pkg>/msg)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    extra: dict[str, Any] = {}
    for d in msg_dirs:
        pkg = d.parent.name
        for f in sorted(d.glob("*.msg")):
            extra.update(get_types_from_msg(f.read_text(encoding="utf-8"), f"{pkg}/msg/{f.stem}"))
    if extra:
        store.register(extra)
    return store


class BagWriter:
    """Record raw CDR messages into ``path`` (a rosbag2 directory), crash-tolerantly."""

    def __init__(
        self, path: str | os.PathLike[str], typestore: Typestore, flush_period: float = 1.0, compress: bool = False
    ) -> None:
        self.final = Path(path)
        if self.final.exists():
            raise BagError(f"{self.final}: already exists; choose another output or remove it")
        self.partial = self.final.with_name(self.final.name + RECORDING_SUFFIX)
        self.moved_aside: Path | None = None  # an earlier unfinished recording, kept
        if self.partial.exists() or self.partial.is_symlink():
            self.moved_aside = move_aside(self.partial, "stale")
        self.partial.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.partial, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:  # zstd chunk compression inside the MCAP: transparent to every MCAP reader
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._typestore = typestore
        self._connections: dict[str, Any] = {}
        self._last_flush = time.monotonic()
        self.flush_period = flush_period
        self.count = 0
        try:
            self._writer.open()
        except Exception as exc:
            raise BagError(f"{self.partial}: cannot open for writing ({exc})") from exc

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        if topic in self._connections:
            return
        if msgtype not in self._typestore.fielddefs:
            raise BagError(f"{self.final}: type {msgtype} of {topic} has no known message definition")
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._typestore, offered_qos_profiles=list(qos)
        )

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self._writer.write(self._connections[topic], int(timestamp_ns), data)
        self.count += 1
        now = time.monotonic()
        if now - self._last_flush >= self.flush_period:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        # rosbags keeps the open chunk in memory; closing it writes it (with its message index)
        # to the MCAP file, and the file flush makes it survive a SIGKILL.
        storage = getattr(self._writer, "storage", None)
        if storage is None:
            return
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())

    def close(self) -> Path:
        self._writer.close()
        # Name the storage file after the final bag, and say so in metadata.yaml.
        old = self.partial / f"{self.partial.name}.mcap"
        new_name = f"{self.final.name}.mcap"
        if old.exists():
            os.replace(old, self.partial / new_name)
            meta = self.partial / "metadata.yaml"
            meta.write_text(meta.read_text(encoding="utf-8").replace(old.name, new_name), encoding="utf-8")
        os.replace(self.partial, self.final)
        return self.final


def _storage_files(path: Path) -> list[Path]:
    """The storage files metadata.yaml names, each confined to the bag directory."""
    import yaml

    try:
        meta = yaml.safe_load((path / "metadata.yaml").read_text(encoding="utf-8"))
        names = meta["rosbag2_bagfile_information"]["relative_file_paths"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{path}/metadata.yaml: unreadable or without relative_file_paths ({exc})") from exc
    if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
        raise BagError(f"{path}/metadata.yaml: relative_file_paths must be a list of file names")
    root = path.resolve()
    files = []
    for name in names:
        f = (path / name).resolve()
        if not f.is_relative_to(root):
            raise BagError(f"{path}/metadata.yaml: storage file '{name}' lies outside the bag directory")
        files.append(f)
    return files


def _schemaless_channels(files: Sequence[Path]) -> list[str]:
    """Topics of MCAP channels without a schema (rosbags yields none of their messages)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    topics = []
    for f in files:
        if f.suffix != ".mcap" or not f.is_file():
            continue
        try:
            with open(f, "rb") as fh:
                summary = make_reader(fh).get_summary()
        except (McapError, OSError, ValueError, EOFError, struct.error):
            continue  # no readable summary: rosbags decides, the count check still guards
        if summary is not None:
            topics += [ch.topic for ch in summary.channels.values() if ch.schema_id == 0]
    return topics


def _mcap_file(path: Path) -> Path:
    if path.is_file():
        return path
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(f"{path}: no MCAP file in this directory")
    return files[0]


class BagReader:
    """Iterate a bag's messages in time order; see the module docstring for what it accepts."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"{self.path}: bag not found")
        self.recovered = False
        self.recovery_reason = ""  # why the bag is read record by record, if it is
        self._reader: Reader | None = None
        self.mcap_files: list[Path] = []  # set when the mcap library reads a rosbag2 directory
        self._files: list[Path] = [self.path] if self.path.is_file() else []
        if self.path.is_dir() and (self.path / "metadata.yaml").exists():
            self._files = _storage_files(self.path)
            try:
                reader = Reader(self.path)
                reader.open()
            except Exception as exc:
                if not sorted(self.path.glob("*.mcap")):
                    raise BagError(f"{self.path}: cannot read bag ({exc})") from exc
                # The index at the MCAP's end is gone; the chunks before the cut are intact.
                self.recovery_reason = str(exc) or type(exc).__name__
            else:
                self._reader = reader
        if self._reader is not None:
            self.topics = [
                TopicInfo(
                    c.topic,
                    c.msgtype,
                    c.msgcount,
                    tuple(c.ext.offered_qos_profiles) if isinstance(c.ext, ConnectionExtRosbag2) else (),
                )
                for c in self._reader.connections
            ]
            self.msgdefs = {c.msgtype: c.msgdef.data for c in self._reader.connections}
            if _schemaless_channels(self._files):
                self.mcap_files = [f for f in self._files if f.suffix == ".mcap"]
        else:
            self._mcap = _mcap_file(self.path)
            self.recovered = True
            self.recovery_reason = self.recovery_reason or "no metadata.yaml"
            self.topics, self.msgdefs = self._scan_mcap()

    def _records(self) -> Iterator[Any]:
        from mcap.exceptions import McapError
        from mcap.stream_reader import StreamReader

        try:
            with open(self._mcap, "rb") as f:
                try:
                    yield from StreamReader(f, skip_magic=False, emit_chunks=False).records
                except (McapError, EOFError, ValueError, KeyError, OSError, struct.error) as exc:
                    # An unfinished recording ends mid-record: what came before is intact.
                    self.truncated = str(exc) or type(exc).__name__
        except OSError as exc:
            raise BagError(f"{self._mcap}: cannot read ({exc})") from exc

    def _scan_mcap(self) -> tuple[list[TopicInfo], dict[str, str]]:
        from mcap.records import Channel, Message, Schema

        self.truncated = ""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        counts: dict[int, int] = {}
        n = 0
        first, last = 2**63, 0
        for rec in self._records():
            n += 1
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
                first, last = min(first, rec.log_time), max(last, rec.log_time)
        self._time_range = (first, last) if last else (0, 0)
        if n == 0:
            raise BagError(f"{self._mcap}: not an MCAP file or empty ({self.truncated or 'no records'})")
        self._channels = channels
        self._schemas = schemas
        topics = [
            TopicInfo(ch.topic, schemas[ch.schema_id].name if ch.schema_id in schemas else "", counts.get(cid, 0), ())
            for cid, ch in channels.items()
        ]
        defs = {s.name: s.data.decode("utf-8", "replace") for s in schemas.values()}
        return topics, defs

    def messages(self, topics: Sequence[str] | None = None) -> Iterator[BagMessage]:
        """Every message (of ``topics``) in receive-time order; BagError if the bag is short."""
        wanted = set(topics) if topics is not None else None
        expected = {t.name: t.count for t in self.topics if wanted is None or t.name in wanted}
        got = dict.fromkeys(expected, 0)
        for msg in self._messages(wanted):
            got[msg.topic] = got.get(msg.topic, 0) + 1
            yield msg
        short = [f"{t} ({got[t]} of {n})" for t, n in expected.items() if got[t] < n]
        if short:
            raise BagError(
                f"{self.path}: fewer messages than the bag counts on {', '.join(short)}; "
                "the storage file is damaged or was written in a form this reader cannot read"
            )

    def _messages(self, wanted: set[str] | None) -> Iterator[BagMessage]:
        if self._reader is not None and self.mcap_files:
            yield from self._mcap_library_messages(wanted)
            return
        if self._reader is not None:
            conns = [c for c in self._reader.connections if wanted is None or c.topic in wanted]
            try:
                for conn, ts, data in self._reader.messages(connections=conns):
                    yield BagMessage(conn.topic, conn.msgtype, int(ts), bytes(data))
            except Exception as exc:
                raise BagError(f"{self.path}: bag is truncated or corrupt ({exc})") from exc
            return
        from mcap.records import Message

        # Streamed, not sorted whole: a long run's recording holds tens of GB of maps and
        # clouds. Messages are written as the recorder receives them, so their receive times
        # rise but for threads that overtake each other; a message waits in the heap until
        # one received REORDER_WINDOW_NS later has been read, so those come out in order.
        pending: list[tuple[int, int, BagMessage]] = []
        newest = -(2**63)
        for seq, rec in enumerate(self._records()):
            if isinstance(rec, Message):
                ch = self._channels.get(rec.channel_id)
                if ch is None or (wanted is not None and ch.topic not in wanted):
                    continue
                schema = self._schemas.get(ch.schema_id)
                msg = BagMessage(ch.topic, schema.name if schema else "", int(rec.log_time), bytes(rec.data))
                newest = max(newest, msg.timestamp)
                heapq.heappush(pending, (msg.timestamp, seq, msg))
                while pending[0][0] < newest - REORDER_WINDOW_NS:
                    yield heapq.heappop(pending)[2]
        while pending:
            yield heapq.heappop(pending)[2]

    def _mcap_library_messages(self, wanted: set[str] | None) -> Iterator[BagMessage]:
        """The rosbag2 directory's MCAP files through the mcap library, types from metadata.yaml."""
        from mcap.exceptions import McapError
        from mcap.reader import make_reader

        types = {t.name: t.msgtype for t in self.topics}
        for f in self.mcap_files:  # a split bag's files follow each other in time
            try:
                with open(f, "rb") as fh:
                    reader = make_reader(fh)
                    for _, channel, message in reader.iter_messages(
                        topics=sorted(wanted) if wanted is not None else None, log_time_order=True
                    ):
                        msgtype = types.get(channel.topic, "")
                        if msgtype:
                            yield BagMessage(channel.topic, msgtype, int(message.log_time), bytes(message.data))
            except (McapError, OSError, ValueError, EOFError, struct.error) as exc:
                raise BagError(f"{f}: MCAP file is truncated or corrupt ({exc})") from exc

    def info(self) -> BagInfo:
        """Files, size, duration, counts and QoS, like ``ros2 bag info``."""
        files = tuple(self._files) if self._files else (self._mcap,)
        size = sum(f.stat().st_size for f in files if f.is_file())
        if self._reader is not None:
            # rosbags' end_time is one past the last message (an exclusive bound).
            start, end = self._reader.start_time, max(self._reader.start_time, self._reader.end_time - 1)
            count = self._reader.message_count
            storage = "mcap" if all(f.suffix == ".mcap" for f in files) else "sqlite3"
            distro = self._reader.ros_distro or ""
            how = "mcap" if self.mcap_files else "rosbags"
        else:
            start, end = self._time_range
            count = sum(t.count for t in self.topics)
            storage, distro, how = "mcap", "", "recovery"
        return BagInfo(self.path, files, size, storage, distro, start, end, count, tuple(self.topics), how)

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

"""rosbag2-compatible MCAP bags: a crash-tolerant writer and a reader for any rosbag2 bag.

Writing uses rosbags' rosbag2 writer (metadata.yaml, offered QoS per topic, message
definitions embedded in the MCAP schemas). A recording goes to ``BAG.recording/`` and is
renamed to ``BAG/`` when it closes, so a complete-looking bag is always complete; the open
chunk is closed and flushed to disk every ``flush_period`` seconds, so a killed recorder leaves
``BAG.recording/`` readable up to the last flushed chunk.

Reading takes a rosbag2 directory (metadata.yaml + storage, sqlite3 or MCAP, as written by
``ros2 bag record`` or by this module), a bare ``.mcap`` file, or an unfinished recording (an
MCAP without summary, read record by record up to its last complete chunk). A directory whose
metadata.yaml survived but whose MCAP was cut (a full disk, a copy stopped half-way) is read
the same way, record by record. Every failure is a :class:`BagError` that names the file and
the problem.

A new recording never deletes anything: an unfinished ``BAG.recording/`` left by a crashed
recorder (still playable) is renamed aside to ``BAG.recording.stale-<time>/``.
"""

from __future__ import annotations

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


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str  # e.g. sensor_msgs/msg/PointCloud2
    count: int
    qos: tuple[Qos, ...]  # offered QoS of the recorded publishers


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
        if self.path.is_dir() and (self.path / "metadata.yaml").exists():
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
        for rec in self._records():
            n += 1
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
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
        wanted = set(topics) if topics is not None else None
        if self._reader is not None:
            conns = [c for c in self._reader.connections if wanted is None or c.topic in wanted]
            try:
                for conn, ts, data in self._reader.messages(connections=conns):
                    yield BagMessage(conn.topic, conn.msgtype, int(ts), bytes(data))
            except Exception as exc:
                raise BagError(f"{self.path}: bag is truncated or corrupt ({exc})") from exc
            return
        from mcap.records import Message

        pending: list[BagMessage] = []
        for rec in self._records():
            if isinstance(rec, Message):
                ch = self._channels.get(rec.channel_id)
                if ch is None or (wanted is not None and ch.topic not in wanted):
                    continue
                schema = self._schemas.get(ch.schema_id)
                pending.append(BagMessage(ch.topic, schema.name if schema else "", int(rec.log_time), bytes(rec.data)))
        pending.sort(key=lambda m: m.timestamp)
        yield from pending

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

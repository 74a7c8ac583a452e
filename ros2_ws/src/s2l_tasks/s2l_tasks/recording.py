"""The bag-file side of recording (no rclpy): rosbag2-layout MCAP folders written from raw CDR,
split by size/duration, crash-safe, and recovered after a kill.

    rec = Recording("bags/s2l_20261214_101500", max_bytes=512 << 20, max_duration_ns=600 * 10**9)
    rec.add_topic(TopicInfo("/s2l/bending/raw", "s2l_msgs/msg/SensorBlock", qos=[...]))
    rec.write("/s2l/bending/raw", log_time_ns, cdr_bytes)   # raw bytes, never deserialised
    rec.flush()                                              # closes the open chunk (crash safety)
    rec.split()                                              # next file: <name>_1.mcap
    rec.close()                                              # summary + metadata.yaml

    writer = BackgroundWriter(rec, flush_period_s=0.25)      # the recorder node uses this one:
    writer.put(topic, log_time_ns, data)                     # never blocks on disk
    report = recover("bags/killed")                          # s2l-bag recover

Layout (the same as `s2l-sim generate` and rosbag2): a folder holding metadata.yaml (version 9,
storage_identifier mcap) and <folder>_0.mcap, <folder>_1.mcap, ... Each .mcap has the `ros2`
profile, CDR channels and one `ros2msg` schema per type holding the message definition text as
rosbag2 writes it (.msg text plus its dependencies), with the RIHS01 type hash, generated from
`s2l_drivers.bags.typestore()` (ROS 2 Jazzy + s2l_msgs).

Crash safety: messages are collected in small uncompressed MCAP chunks and each chunk is closed
and handed to the OS at least every `flush_period_s` (<= 0.5 s). A SIGKILL therefore loses the
open chunk and whatever is still queued: at most ~flush_period_s of data (measured in
bench/bench_recorder.py). What the kill leaves is a file without summary/footer and no
metadata.yaml (or one listing only the files closed by earlier splits); `recover()` reads each
file sequentially up to the break and rewrites it as a complete file.
"""
from __future__ import annotations

import os
import queue
import re
import threading
import time
from dataclasses import dataclass, field
from io import StringIO
from pathlib import Path
from typing import Callable, Iterable, Optional

from mcap.writer import CompressionType, Writer

LIBRARY = "s2l_tasks.recording"
#: Upper bound of the chunk-close period: with it, a SIGKILL loses < 1 s (issue 6 item 3).
MAX_FLUSH_PERIOD_S = 0.5
#: Chunks also close at this size, so a burst of camera frames does not grow one chunk forever.
CHUNK_BYTES = 4 << 20


class RecordingError(RuntimeError):
    """A bag cannot be written or recovered; the message names the path and the reason."""


def type_definition(msgtype: str) -> tuple[str, str]:
    """(message definition text as rosbag2 stores it, RIHS01 hash) of a ROS type name.

    KeyError when the type is not in the typestore (ROS 2 Jazzy + s2l_msgs): such a topic cannot be
    recorded with its definition embedded."""
    from s2l_drivers.bags import typestore

    ts = typestore()
    if msgtype not in ts.types:
        raise KeyError(f"type {msgtype!r} has no definition in the typestore (ROS 2 Jazzy + s2l_msgs)")
    msgdef, _ = ts.generate_msgdef(msgtype, ros_version=2)
    return msgdef, ts.hash_rihs01(msgtype)


def qos_dict(reliability: str, durability: str, depth: int, history: str = "keep_last") -> dict:
    """One offered QoS profile in the rosbag2 metadata v9 form (what rosbags' parse_qos reads)."""
    infinite = {"sec": 2147483647, "nsec": 4294967295}  # rmw's "infinite" duration
    return {"history": history, "depth": int(depth), "reliability": reliability,
            "durability": durability, "deadline": dict(infinite), "lifespan": dict(infinite),
            "liveliness": "automatic", "liveliness_lease_duration": dict(infinite),
            "avoid_ros_namespace_conventions": False}


def _yaml():
    from ruamel.yaml import YAML  # what rosbags uses, so metadata.yaml looks the same

    y = YAML(typ="safe")
    y.default_flow_style = False
    return y


def _dump_yaml(data) -> str:
    s = StringIO()
    _yaml().dump(data, s)
    return s.getvalue()


@dataclass
class TopicInfo:
    name: str
    type: str
    #: offered QoS profiles (qos_dict), stored in metadata.yaml and the channel metadata
    qos: list = field(default_factory=list)
    definition: str = ""
    rihs01: str = ""

    def __post_init__(self):
        if not self.definition:
            self.definition, self.rihs01 = type_definition(self.type)


@dataclass
class FileSummary:
    """One .mcap file of a bag as metadata.yaml lists it."""
    path: str                       # relative to the bag folder
    counts: dict = field(default_factory=dict)   # topic -> messages
    start_ns: Optional[int] = None
    end_ns: Optional[int] = None

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def add(self, topic: str, t_ns: int) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.start_ns = t_ns if self.start_ns is None else min(self.start_ns, t_ns)
        self.end_ns = t_ns if self.end_ns is None else max(self.end_ns, t_ns)


def bag_information(files: list[FileSummary], topics: dict[str, TopicInfo]) -> dict:
    """The rosbag2_bagfile_information mapping (rosbag2 metadata version 9) of a bag's files."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    totals: dict[str, int] = {}
    for f in files:
        for t, n in f.counts.items():
            totals[t] = totals.get(t, 0) + n
    return {
        "version": 9,
        "storage_identifier": "mcap",
        "relative_file_paths": [f.path for f in files],
        "duration": {"nanoseconds": (max(ends) - start) if ends else 0},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(totals.values()),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": "cdr",
                                "offered_qos_profiles": list(t.qos),
                                "type_description_hash": t.rihs01},
             "message_count": totals.get(t.name, 0)}
            for t in topics.values() if t.name in totals],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": f.path,
                   "starting_time": {"nanoseconds_since_epoch": f.start_ns or 0},
                   "duration": {"nanoseconds": (f.end_ns - f.start_ns) if f.start_ns is not None else 0},
                   "message_count": f.message_count} for f in files],
        "custom_data": None,
        "ros_distro": "jazzy",
    }


def write_metadata(folder: Path, files: list[FileSummary], topics: dict[str, TopicInfo]) -> Path:
    """Write folder/metadata.yaml atomically (tmp + rename: a kill never leaves half a file)."""
    text = _dump_yaml({"rosbag2_bagfile_information": bag_information(files, topics)})
    target = Path(folder) / "metadata.yaml"
    tmp = target.with_suffix(".yaml.tmp")
    tmp.write_text(text, "utf8")
    os.replace(tmp, target)
    return target


class McapFile:
    """One .mcap file being written: ros2 profile, CDR channels, small uncompressed chunks."""

    def __init__(self, path: Path):
        self.path = Path(path)
        try:
            self._stream = open(self.path, "xb")  # never overwrite a recording
        except FileExistsError:
            raise RecordingError(f"{self.path} already exists; not overwriting it") from None
        self._writer = Writer(self._stream, chunk_size=CHUNK_BYTES, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._pending = 0
        self.summary = FileSummary(self.path.name)

    def _channel(self, topic: TopicInfo) -> int:
        cid = self._channels.get(topic.name)
        if cid is None:
            sid = self._schemas.get(topic.type)
            if sid is None:
                sid = self._writer.register_schema(topic.type, "ros2msg", topic.definition.encode())
                self._schemas[topic.type] = sid
                self._pending += len(topic.definition) + len(topic.type) + 20
            cid = self._writer.register_channel(
                topic.name, "cdr", sid,
                {"offered_qos_profiles": _dump_yaml(list(topic.qos)).strip() if topic.qos else "",
                 "topic_type_hash": topic.rihs01})
            self._channels[topic.name] = cid
            self._pending += len(topic.name) + 200  # channel record with its QoS text
        return cid

    def write(self, topic: TopicInfo, log_time_ns: int, data: bytes) -> None:
        cid = self._channel(topic)
        self._writer.add_message(cid, log_time_ns, data, log_time_ns,
                                 sequence=self.summary.counts.get(topic.name, 0))
        self.summary.add(topic.name, log_time_ns)
        self._pending += len(data) + 31  # record overhead; chunks close at CHUNK_BYTES anyway

    @property
    def size(self) -> int:
        """Bytes on disk plus those in the open chunk."""
        return self._stream.tell() + self._pending

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS (survives a SIGKILL of this process)."""
        self._writer.flush()
        self._pending = 0

    def close(self, info: Optional[dict] = None) -> FileSummary:
        self._writer.flush()
        if info is not None:
            # rosbag2 keeps a copy of the bag information in the file ("rosbag2" metadata record),
            # so the file alone can be re-indexed.
            self._writer.add_metadata("rosbag2", {"serialized_metadata": _dump_yaml(info).strip()})
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        return self.summary


class Recording:
    """A rosbag2 folder being recorded: <name>_0.mcap, <name>_1.mcap, ... and metadata.yaml."""

    def __init__(self, folder: str | os.PathLike, max_bytes: int = 0, max_duration_ns: int = 0):
        self.folder = Path(folder)
        if self.folder.exists():
            raise RecordingError(f"bag folder {self.folder} already exists; choose a new path")
        self.folder.mkdir(parents=True)
        self.max_bytes = int(max_bytes)
        self.max_duration_ns = int(max_duration_ns)
        self.topics: dict[str, TopicInfo] = {}
        self.closed_files: list[FileSummary] = []
        self.current = McapFile(self._file_path(0))

    def _file_path(self, index: int) -> Path:
        return self.folder / f"{self.folder.name}_{index}.mcap"

    def add_topic(self, topic: TopicInfo) -> None:
        self.topics[topic.name] = topic

    @property
    def files(self) -> list[FileSummary]:
        return self.closed_files + [self.current.summary]

    @property
    def message_count(self) -> int:
        return sum(f.message_count for f in self.files)

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        info = self.topics.get(topic)
        if info is None:
            raise RecordingError(f"topic {topic!r} was not added to the recording")
        start = self.current.summary.start_ns
        if (self.max_duration_ns and start is not None
                and log_time_ns - start >= self.max_duration_ns):
            self.split()
        self.current.write(info, log_time_ns, data)
        if self.max_bytes and self.current.size >= self.max_bytes:
            self.split()

    def flush(self) -> None:
        self.current.flush()

    def split(self) -> Optional[Path]:
        """Close the current file and continue in the next one; no-op on an empty file."""
        if self.current.summary.message_count == 0:
            return None
        self.closed_files.append(self.current.close(bag_information(self.files, self.topics)))
        self.current = McapFile(self._file_path(len(self.closed_files)))
        write_metadata(self.folder, self.closed_files, self.topics)
        return self.current.path

    def close(self) -> list[FileSummary]:
        """Finish the open file (dropped if it holds nothing) and write metadata.yaml."""
        if self.current.summary.message_count == 0 and self.closed_files:
            self.current.close()
            self.current.path.unlink()
            files = self.closed_files
        else:
            files = self.closed_files + [self.current.close(bag_information(self.files, self.topics))]
        write_metadata(self.folder, files, self.topics)
        self.closed_files, self.current = files, None
        return files


_CONTROL = object()  # marks writer-thread commands in the queue (messages are (topic, t, data))


class BackgroundWriter:
    """Writes a Recording from its own thread so that callers (subscription callbacks) never wait
    for the disk; closes a chunk at least every flush_period_s.

    put() only enqueues. A write error (disk full, ...) stops the writer; `error` then says why and
    later messages are counted in `dropped` instead of being written; everything flushed so far
    stays a recoverable bag."""

    def __init__(self, recording: Recording, flush_period_s: float = 0.25,
                 on_error: Optional[Callable[[str], None]] = None):
        if not 0 < flush_period_s <= MAX_FLUSH_PERIOD_S:
            raise ValueError(f"flush_period_s must be in (0, {MAX_FLUSH_PERIOD_S}], got {flush_period_s}")
        self.recording = recording
        self.flush_period_s = flush_period_s
        self.error: Optional[str] = None
        self.dropped = 0
        self.written = 0
        self.max_queue = 0
        self._on_error = on_error
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="s2l-bag-writer", daemon=True)
        self._thread.start()

    @property
    def folder(self) -> Path:
        return self.recording.folder

    def add_topic(self, topic: TopicInfo) -> None:
        self._queue.put((_CONTROL, "topic", topic))

    def put(self, topic: str, log_time_ns: int, data: bytes) -> None:
        if self.error is not None or self._closed:
            self.dropped += 1
            return
        self._queue.put((topic, log_time_ns, data))

    def request_split(self) -> None:
        self._queue.put((_CONTROL, "split"))

    @property
    def queued(self) -> int:
        return self._queue.qsize()

    def close(self, timeout: float = 30.0) -> list[FileSummary]:
        """Write everything queued, finish the bag (metadata.yaml) and stop the thread."""
        self._closed = True
        done = threading.Event()
        result: list = []
        self._queue.put((_CONTROL, "close", done, result))
        if not done.wait(timeout):
            raise RecordingError(f"bag writer did not finish {self.folder} within {timeout} s")
        self._thread.join(timeout)
        return result

    def _fail(self, exc: BaseException) -> None:
        self.error = f"writing {self.folder} failed: {exc}"
        if self._on_error is not None:
            self._on_error(self.error)

    def _handle(self, item) -> bool:
        """Returns False once the writer has finished."""
        if item[0] is not _CONTROL:
            if self.error is None:
                try:
                    self.recording.write(*item)
                    self.written += 1
                except Exception as exc:  # noqa: BLE001 - any write failure stops the writer
                    self._fail(exc)
            else:
                self.dropped += 1
            return True
        kind = item[1]
        if kind == "topic":
            self.recording.add_topic(item[2])
        elif kind == "split" and self.error is None:
            try:
                self.recording.split()
            except Exception as exc:  # noqa: BLE001
                self._fail(exc)
        elif kind == "close":
            done, result = item[2], item[3]
            try:
                if self.error is None:
                    result.extend(self.recording.close())
                else:
                    self.recording.flush()
            except Exception as exc:  # noqa: BLE001
                self._fail(exc)
            finally:
                done.set()
            return False
        return True

    def _run(self) -> None:
        next_flush = time.monotonic() + self.flush_period_s
        while True:
            try:
                item = self._queue.get(timeout=max(0.0, next_flush - time.monotonic()))
            except queue.Empty:
                item = None
            if item is not None:
                self.max_queue = max(self.max_queue, self._queue.qsize() + 1)
                if not self._handle(item):
                    return
            if time.monotonic() >= next_flush:
                if self.error is None:
                    try:
                        self.recording.flush()
                    except Exception as exc:  # noqa: BLE001
                        self._fail(exc)
                next_flush = time.monotonic() + self.flush_period_s


# ---------------------------------------------------------------------------------------------
# Recovery of a killed recording


@dataclass
class RecoveredFile:
    path: str
    status: str                     # "complete" (had its footer) | "recovered" | "empty"
    summary: FileSummary
    dropped_bytes: int = 0          # bytes after the last complete record
    error: str = ""                 # why the sequential read stopped


@dataclass
class RecoveryReport:
    folder: Path
    files: list[RecoveredFile]
    topics: dict[str, TopicInfo]

    @property
    def message_count(self) -> int:
        return sum(f.summary.message_count for f in self.files)

    def text(self) -> str:
        lines = [f"bag {self.folder}:"]
        for f in self.files:
            extra = f" ({f.dropped_bytes} bytes after the last complete record dropped: {f.error})" \
                if f.status == "recovered" else ""
            lines.append(f"  {f.path}: {f.status}, {f.summary.message_count} messages{extra}")
        counts: dict[str, int] = {}
        for f in self.files:
            for t, n in f.summary.counts.items():
                counts[t] = counts.get(t, 0) + n
        for t in sorted(counts):
            lines.append(f"  {t:<28} {counts[t]:>8} messages")
        starts = [f.summary.start_ns for f in self.files if f.summary.start_ns is not None]
        ends = [f.summary.end_ns for f in self.files if f.summary.end_ns is not None]
        if starts:
            lines.append(f"  time range {min(starts) * 1e-9:.3f} .. {max(ends) * 1e-9:.3f} s "
                         f"({(max(ends) - min(starts)) * 1e-9:.3f} s), {self.message_count} messages")
        return "\n".join(lines)


def _file_index(path: Path) -> tuple:
    m = re.search(r"_(\d+)\.mcap$", path.name)
    return (int(m.group(1)) if m else -1, path.name)


def mcap_files(folder: Path) -> list[Path]:
    """The .mcap files of a bag folder in split order (<name>_0, <name>_1, ...)."""
    return sorted(Path(folder).glob("*.mcap"), key=_file_index)


def _topic_from_channel(channel, schema) -> TopicInfo:
    qos_text = channel.metadata.get("offered_qos_profiles", "")
    qos = _yaml().load(qos_text) if qos_text else []
    definition = schema.data.decode() if schema is not None else ""
    rihs01 = channel.metadata.get("topic_type_hash", "")
    name = schema.name if schema is not None else ""
    if not rihs01 or not definition:
        try:
            d, h = type_definition(name)
            definition, rihs01 = definition or d, rihs01 or h
        except KeyError:
            pass
    return TopicInfo(channel.topic, name, qos or [], definition or "\n", rihs01)


def _complete_summary(path: Path):
    """The summary of a complete MCAP file (footer and summary section), else None."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            return make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - any failure means "not complete"
        return None


def _summary_of_complete(path: Path, summary) -> tuple[FileSummary, dict[str, TopicInfo]]:
    from mcap.reader import make_reader

    topics = {ch.topic: _topic_from_channel(ch, summary.schemas.get(ch.schema_id))
              for ch in summary.channels.values()}
    fs = FileSummary(path.name)
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            fs.add(channel.topic, message.log_time)
    return fs, topics


def _rewrite(src: Path, dst: Path) -> tuple[FileSummary, dict[str, TopicInfo], int, str]:
    """Copy every complete record of a (possibly truncated) MCAP file into a complete file."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, Schema] = {}
    topics_by_channel: dict[int, TopicInfo] = {}
    out = McapFile(dst)
    good_end = 0
    error = ""
    with open(src, "rb") as f:
        reader = StreamReader(f, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    topics_by_channel[record.id] = _topic_from_channel(record, schemas.get(record.schema_id))
                elif isinstance(record, Message):
                    topic = topics_by_channel.get(record.channel_id)
                    if topic is None:
                        continue  # a message of an unknown channel cannot be decoded by anyone
                    out.write(topic, record.log_time, record.data)
                # the stream position after a record is the end of the last complete one (chunks
                # are read whole before their records are yielded)
                good_end = f.tell()
        except Exception as exc:  # noqa: BLE001 - EndOfFile, truncated record, bad CRC, ...
            error = f"{type(exc).__name__}: {exc}".strip(": ") or type(exc).__name__
    size = src.stat().st_size
    topics = {t.name: t for t in topics_by_channel.values()}
    summary = out.close(None)
    return summary, topics, max(0, size - good_end), error or "no footer"


def recover(folder: str | os.PathLike, out: str | os.PathLike | None = None) -> RecoveryReport:
    """Turn a killed recording into a valid bag.

    Every .mcap file of `folder` is read: complete files are kept as they are; a file without
    summary/footer is read sequentially up to the break and rewritten with every complete record
    (written next to it, verified, then moved over it: the original is replaced only by a
    readable file). metadata.yaml is (re)written listing all files. With `out`, the recovered bag
    is written to that new folder and `folder` is left untouched."""
    import shutil

    src_folder = Path(folder)
    if not src_folder.is_dir():
        raise RecordingError(f"{src_folder} is not a bag folder")
    files = mcap_files(src_folder)
    if not files:
        raise RecordingError(f"{src_folder} holds no .mcap files")
    dst_folder = Path(out) if out is not None else src_folder
    if out is not None:
        if dst_folder.exists():
            raise RecordingError(f"output folder {dst_folder} already exists; choose a new path")
        dst_folder.mkdir(parents=True)
    recovered: list[RecoveredFile] = []
    topics: dict[str, TopicInfo] = {}
    for src in files:
        summary = _complete_summary(src)
        if summary is not None:
            fs, file_topics = _summary_of_complete(src, summary)
            if out is not None:
                shutil.copy2(src, dst_folder / src.name)
            recovered.append(RecoveredFile(src.name, "complete", fs))
        else:
            tmp = dst_folder / (src.name + ".recovering")
            if tmp.exists():
                tmp.unlink()  # left by an interrupted earlier recover; the source is intact
            fs, file_topics, dropped, error = _rewrite(src, tmp)
            if _complete_summary(tmp) is None:
                raise RecordingError(f"recovered copy of {src} does not read back; original kept")
            fs.path = src.name
            os.replace(tmp, dst_folder / src.name)
            recovered.append(RecoveredFile(src.name, "recovered" if fs.message_count else "empty",
                                           fs, dropped, error))
        for name, t in file_topics.items():
            topics.setdefault(name, t)
    write_metadata(dst_folder, [f.summary for f in recovered], topics)
    return RecoveryReport(dst_folder, recovered, topics)


def topic_counts(files: Iterable[FileSummary]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for f in files:
        for t, n in f.counts.items():
            counts[t] = counts.get(t, 0) + n
    return counts

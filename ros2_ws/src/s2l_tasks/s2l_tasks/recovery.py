"""Recovery of a killed recording (``s2l-bag recover``): every complete record of a file that
lost its summary and footer is copied into a complete file; metadata.yaml is rewritten.

    report = recover("bags/killed")          # in place
    report = recover("bags/killed", "fixed")  # into a new folder, the source untouched
    print(report.text())

A SIGKILL leaves the last file of a recording without summary/footer and no metadata.yaml (or
one written at the last split). Complete files are kept byte for byte; a broken one is read
sequentially (mcap ``StreamReader``) up to the break and rewritten with the bag layer's
``McapFile``; schemas, QoS and hashes are taken from the file's own records, else from the
typestore (``s2l_common.bags``).
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from s2l_common.bags.definitions import type_definition
from s2l_common.bags.metadata import FileSummary, TopicInfo, load_yaml, topic_totals, write_metadata
from s2l_common.bags.reading import mcap_files
from s2l_common.bags.writing import McapFile

from .recording import LIBRARY, RecordingError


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
        counts = topic_totals(f.summary for f in self.files)
        for t in sorted(counts):
            lines.append(f"  {t:<28} {counts[t]:>8} messages")
        starts = [f.summary.start_ns for f in self.files if f.summary.start_ns is not None]
        ends = [f.summary.end_ns for f in self.files if f.summary.end_ns is not None]
        if starts:
            lines.append(f"  time range {min(starts) * 1e-9:.3f} .. {max(ends) * 1e-9:.3f} s "
                         f"({(max(ends) - min(starts)) * 1e-9:.3f} s), {self.message_count} messages")
        return "\n".join(lines)


def _topic_from_channel(channel, schema) -> TopicInfo:
    qos_text = channel.metadata.get("offered_qos_profiles", "")
    qos = load_yaml(qos_text) if qos_text else []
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
    except Exception:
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
    out = McapFile(dst, library=LIBRARY)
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
        except Exception as exc:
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
    readable file). metadata.yaml is (re)written listing all files.

    Args:
        folder: the killed recording's folder.
        out: write the recovered bag to this new folder instead, leaving `folder` untouched.

    Returns:
        What was found and done per file.

    Raises:
        RecordingError: `folder` is not a folder of .mcap files, `out` exists, or a rewritten
            file does not read back (the original is then kept).
    """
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

"""Recovery of a killed recording (``s2l-bag recover``): every complete record of a file that
lost its summary and footer is copied into a complete file of a new bag; the killed recording
itself is only read.

    report = recover("bags/killed")           # writes bags/killed.recovered
    report = recover("bags/killed", "fixed")  # writes fixed
    print(report.text())

A SIGKILL leaves the last file of a recording without summary/footer and no metadata.yaml (or
one written at the last split). Complete files are copied byte for byte; a broken one is read
sequentially (mcap ``StreamReader``) up to the break and rewritten with the bag layer's
``McapFile``; schemas, QoS and hashes are taken from the file's own records, else from the
typestore (``s2l_common.bags``). The new bag is read back (each file's summary, then the whole
bag through the bag layer) before it is reported; on any failure it is removed again.

A kill only ever cuts a file short. A file that is not the start of an MCAP file (bad magic,
bytes that do not parse although more follow) is refused with the parse error instead of being
"recovered" as an empty file, and so is a bag from which not one message can be read (e.g. its
only file cut inside the first chunk): an empty bag and "ok" would hide that the data is lost.
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from s2l_common.bags.definitions import type_definition
from s2l_common.bags.metadata import FileSummary, TopicInfo, load_yaml, topic_totals, write_metadata
from s2l_common.bags.reading import BagReadError, bag_summary, mcap_files
from s2l_common.bags.writing import McapFile

from .recording import LIBRARY, RecordingError

#: ``s2l-bag recover PATH`` writes the recovered bag beside PATH, named PATH + this suffix.
RECOVERED_SUFFIX = ".recovered"


@dataclass
class RecoveredFile:
    path: str
    status: str                     # "complete" (had its footer) | "recovered" | "empty"
    summary: FileSummary
    dropped_bytes: int = 0          # bytes after the last complete record
    error: str = ""                 # why the sequential read stopped


@dataclass
class RecoveryReport:
    source: Path                    # the killed recording (unchanged)
    folder: Path                    # the recovered bag
    files: list[RecoveredFile]
    topics: dict[str, TopicInfo]

    @property
    def message_count(self) -> int:
        return sum(f.summary.message_count for f in self.files)

    def text(self) -> str:
        lines = [f"bag {self.source}:"]
        for f in self.files:
            extra = f" ({f.dropped_bytes} bytes after the last complete record dropped: {f.error})" \
                if f.status != "complete" else ""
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


def default_output(folder: str | os.PathLike) -> Path:
    """Where ``recover(folder)`` writes: beside ``folder``, named ``<folder>.recovered``."""
    src = Path(folder).absolute()
    return src.with_name(src.name + RECOVERED_SUFFIX)


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}".strip(": ") or type(exc).__name__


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
    """(summary, None) of a complete MCAP file (footer and summary section), else (None, why)."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception as exc:
        return None, _describe(exc)
    return (summary, None) if summary is not None else (None, "no summary section")


def _summary_of_complete(path: Path, summary) -> tuple[FileSummary, dict[str, TopicInfo]]:
    """Counts and topics of a complete file, every message read (a damaged chunk raises)."""
    from mcap.reader import make_reader

    topics = {ch.topic: _topic_from_channel(ch, summary.schemas.get(ch.schema_id))
              for ch in summary.channels.values()}
    fs = FileSummary(path.name)
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            fs.add(channel.topic, message.log_time)
    return fs, topics


def _zeros_from(path: Path, offset: int) -> bool:
    """Whether everything from ``offset`` to the end of the file is zero bytes (a filesystem
    that lost the data of a file's last blocks leaves zeros, as good as a cut there)."""
    with open(path, "rb") as f:
        f.seek(offset)
        while block := f.read(1 << 20):
            if block.count(0) != len(block):
                return False
    return True


def _starts_like_mcap(path: Path) -> bool:
    """Whether the file begins with the MCAP magic, or with the start of it (cut right after
    it was created), or is empty."""
    from mcap.writer import MCAP0_MAGIC

    with open(path, "rb") as f:
        start = f.read(len(MCAP0_MAGIC))
    return start == MCAP0_MAGIC[:len(start)]


def _rewrite(src: Path, dst: Path) -> tuple[FileSummary, dict[str, TopicInfo], int, str]:
    """Copy every complete record of a (possibly cut off) MCAP file into a complete file.

    Returns:
        The new file's summary, its topics, the bytes of ``src`` after the last complete
        record, and why the read stopped.

    Raises:
        RecordingError: ``src`` is not an MCAP file, or does not parse before its end (a kill
            only cuts a file short: this one is damaged); nothing is left at ``dst``.
    """
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    if not _starts_like_mcap(src):
        raise RecordingError(f"cannot recover {src}: it is not an MCAP file (its first bytes are "
                             "not the MCAP magic)")
    schemas: dict[int, Schema] = {}
    topics_by_channel: dict[int, TopicInfo] = {}
    size = src.stat().st_size
    out = McapFile(dst, library=LIBRARY)
    good_end = 0
    error = ""
    stopped_at = size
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
            error, stopped_at = _describe(exc), f.tell()
    summary = out.close(None)
    # A kill leaves a prefix of a valid file: its read fails only where the bytes end. A read
    # failing with more (non-zero) bytes to come is damage, which copying a prefix would hide.
    if error and stopped_at < size and not _zeros_from(src, good_end):
        dst.unlink()
        raise RecordingError(f"cannot recover {src}: it does not parse at byte {good_end} of {size} "
                             f"({error}): a killed recording is only cut short, this file is "
                             "damaged")
    topics = {t.name: t for t in topics_by_channel.values()}
    return summary, topics, max(0, size - good_end), error


def _check_copy(dst: Path, expected: FileSummary) -> None:
    """A written file reads back with its summary and the messages counted for it."""
    summary, why = _complete_summary(dst)
    stats = getattr(summary, "statistics", None) if summary is not None else None
    if summary is None or (stats is not None and stats.message_count != expected.message_count):
        got = "unreadable" if summary is None else f"{stats.message_count} messages"
        raise RecordingError(f"the recovered copy {dst} does not read back ({got}, "
                             f"{expected.message_count} expected{'; ' + why if why else ''})")


def _recover_file(src: Path, dst: Path) -> tuple[RecoveredFile, dict[str, TopicInfo]]:
    summary, why = _complete_summary(src)
    if summary is not None:
        try:
            fs, topics = _summary_of_complete(src, summary)
        except Exception as exc:   # a footer, but a damaged chunk: read it like a cut file
            why = f"a message does not read ({_describe(exc)})"
        else:
            shutil.copy2(src, dst)
            _check_copy(dst, fs)
            return RecoveredFile(src.name, "complete", fs), topics
    fs, topics, dropped, error = _rewrite(src, dst)
    if not error:   # the sequential read reached the footer: the index was what failed
        error = f"footer found, but {why}"
    fs.path = src.name
    _check_copy(dst, fs)
    return RecoveredFile(src.name, "recovered" if fs.message_count else "empty", fs, dropped, error), topics


def recover(folder: str | os.PathLike, out: str | os.PathLike | None = None) -> RecoveryReport:
    """Turn a killed recording into a valid bag, in a new folder; ``folder`` is only read.

    Every .mcap file of ``folder`` is read in split order: complete files are copied as they
    are; a file without summary/footer is read sequentially up to the break and every complete
    record is written to a complete file. The new bag gets a metadata.yaml listing all files
    and is read back before this returns.

    Args:
        folder: the killed recording's folder.
        out: the new bag folder (must not exist); default ``<folder>.recovered`` beside it.

    Returns:
        What was found and done per file; ``folder`` of the report is the new bag.

    Raises:
        RecordingError: ``folder`` is not a folder of .mcap files, ``out`` exists, a file is
            damaged or no MCAP file (the parse error is named), not one message can be
            recovered, or the new bag does not read back. The new
            folder is then removed; ``folder`` is never changed.
    """
    src_folder = Path(folder)
    if not src_folder.is_dir():
        raise RecordingError(f"{src_folder} is not a bag folder")
    files = mcap_files(src_folder)
    if not files:
        raise RecordingError(f"{src_folder} holds no .mcap files")
    dst_folder = Path(out) if out is not None else default_output(src_folder)
    if dst_folder.exists() or dst_folder.is_symlink():
        raise RecordingError(f"output folder {dst_folder} already exists (an earlier recover?); "
                             "choose a new one with --out")
    dst_folder.mkdir(parents=True)
    try:
        return _recover_into(src_folder, files, dst_folder)
    except RecordingError as exc:
        shutil.rmtree(dst_folder, ignore_errors=True)   # ours: created above
        raise RecordingError(f"{exc}; {src_folder} is unchanged, nothing was written") from None
    except BaseException:
        shutil.rmtree(dst_folder, ignore_errors=True)
        raise


def _recover_into(src_folder: Path, files: list[Path], dst_folder: Path) -> RecoveryReport:
    recovered: list[RecoveredFile] = []
    topics: dict[str, TopicInfo] = {}
    for src in files:
        rf, file_topics = _recover_file(src, dst_folder / src.name)
        recovered.append(rf)
        for name, t in file_topics.items():
            topics.setdefault(name, t)
    total = sum(f.summary.message_count for f in recovered)
    if total == 0:   # an empty bag is no recovery: say what the files held instead
        f = max(recovered, key=lambda f: f.dropped_bytes)
        raise RecordingError(f"nothing to recover from {src_folder / f.path}: no complete message in it "
                             f"({f.dropped_bytes} bytes after the last complete record: {f.error})")
    write_metadata(dst_folder, [f.summary for f in recovered], topics)
    try:
        readback = bag_summary(dst_folder).message_count
    except BagReadError as exc:
        raise RecordingError(f"the recovered bag {dst_folder} does not read back: {exc}") from None
    if readback != total:
        raise RecordingError(f"the recovered bag {dst_folder} reads back {readback} messages, "
                             f"{total} were written")
    return RecoveryReport(src_folder, dst_folder, recovered, topics)

"""Opening and reading rosbag2 bags: the only place that opens rosbags' ``AnyReader``.

Every bag is opened with the project's typestore as the default (``typestore.typestore()``): a
bag with embedded definitions (every bag written here, rosbag2's) is decoded from those, a bag
without them with ROS 2 Jazzy + s2l_msgs. A folder without metadata.yaml is refused with a hint
when it looks like a killed recording (``s2l-bag recover``). Whatever goes wrong while a bag is
read (a damaged file, a metadata.yaml that does not add up) comes out as one ``BagReadError``
naming the bag. A .mcap file of the folder that metadata.yaml does not list (a recorder killed
right after a split) is not read; ``BagSummary.unlisted`` names it so that tools can say so.

    summary = bag_summary("bags/run1")                   # topics, counts, QoS, time range (index only)
    for topic, msgtype, t_ns, msg in read_messages("bags/run1", ["/s2l/trial/events"]): ...
    for topic, t_ns, raw in raw_messages("bags/run1", start_ns=t0): ...     # CDR bytes, unchanged
"""
from __future__ import annotations

import os
import re
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from .metadata import METADATA_FILE
from .qos import qos_dict
from .typestore import typestore


class BagReadError(ValueError):
    """A path is not a readable bag; the message names it, the reason and what to do.

    The message is one line: a reason quoted from a library (a YAML parser's error spans
    several lines) has its line breaks replaced by spaces.
    """

    def __init__(self, message: str):
        super().__init__(re.sub(r"\s*\n\s*", " ", str(message)).strip())


def check_bag_folder(path: str | os.PathLike) -> Path:
    """The path of a rosbag2 folder.

    Args:
        path: a bag folder.

    Returns:
        It, as a Path.

    Raises:
        BagReadError: it holds no metadata.yaml (with the recover hint when it has .mcap files).
    """
    p = Path(path)
    if not (p / METADATA_FILE).is_file():
        hint = "; it looks like a killed recording: run `s2l-bag recover PATH` first" \
            if p.is_dir() and any(p.glob("*.mcap")) else ""
        raise BagReadError(f"{p} is not a rosbag2 folder with metadata.yaml{hint}")
    return p


@contextmanager
def open_bag(path: str | os.PathLike):
    """A bag opened for reading (context manager yielding the rosbags ``AnyReader``).

    Args:
        path: a rosbag2 folder.

    Raises:
        BagReadError: not a bag folder, or rosbags cannot open it (the reason is in the message).
    """
    from rosbags.highlevel import AnyReader

    p = check_bag_folder(path)
    try:
        reader = AnyReader([p], default_typestore=typestore())
        reader.open()
    except Exception as exc:
        raise _read_error(p, exc) from None
    try:
        yield reader
    finally:
        reader.close()


def _read_error(path: Path, exc: Exception) -> BagReadError:
    """The one-line error for a bag that rosbags (or its files) failed on."""
    if isinstance(exc, BagReadError):
        return exc
    return BagReadError(f"cannot read bag {path} ({type(exc).__name__}: {exc}); give a complete "
                        "rosbag2 folder (a killed recording needs `s2l-bag recover` first)")


def unlisted_files(path: str | os.PathLike) -> list[Path]:
    """The .mcap files of a bag folder that its metadata.yaml does not list, in split order.

    A recorder killed right after a split leaves the new file unlisted; readers see only the
    listed ones (``s2l-bag recover`` writes a bag that includes it).

    Args:
        path: a rosbag2 folder.

    Returns:
        Those files (empty when metadata.yaml lists them all or cannot be read).
    """
    from .metadata import read_metadata

    try:
        listed = {Path(f).name for f in read_metadata(path)["relative_file_paths"]}
    except Exception:   # not for this function to judge: open_bag says what is wrong
        return []
    return [f for f in mcap_files(path) if f.name not in listed]


@dataclass
class BagTopic:
    """One topic of a bag, from its index."""

    name: str
    type: str
    count: int
    #: offered QoS profiles recorded for it (``qos.qos_dict`` form; may be empty)
    qos: list = field(default_factory=list)


@dataclass
class BagSummary:
    """A bag's index: its topics and time range (nothing deserialised)."""

    path: Path
    topics: dict[str, BagTopic]
    message_count: int
    start_ns: int           # log time of the first message (0 for an empty bag)
    end_ns: int             # log time of the last message (0 for an empty bag)
    #: .mcap files of the folder that metadata.yaml does not list: not read (``unlisted_files``)
    unlisted: list[Path] = field(default_factory=list)

    def unlisted_warning(self) -> str:
        """A warning naming the unlisted files and the fix, or "" when there are none."""
        if not self.unlisted:
            return ""
        names = ", ".join(f.name for f in self.unlisted)
        one = len(self.unlisted) == 1
        return (f"{self.path}: {names} {'is' if one else 'are'} not listed in metadata.yaml (a recorder "
                f"killed after a split?) and not read; `s2l-bag recover {self.path}` writes a bag that "
                f"includes {'it' if one else 'them'}")

    @property
    def duration_ns(self) -> int:
        """Log time from the first message to the last [ns] (0 for an empty bag)."""
        return self.end_ns - self.start_ns


def _offered(q) -> dict:
    """A rosbags ``Qos`` as a qos_dict mapping."""
    return qos_dict(q.reliability.name.lower(), q.durability.name.lower(), q.depth, q.history.name.lower())


def bag_summary(path: str | os.PathLike) -> BagSummary:
    """The index of a bag: per-topic type, count and offered QoS, message count, time range.

    Raises:
        BagReadError: as :func:`open_bag`, or the index does not add up.
    """
    with open_bag(path) as reader:
        try:
            topics: dict[str, BagTopic] = {}
            for c in reader.connections:
                if not (isinstance(c.topic, str) and c.topic) or not (isinstance(c.msgtype, str) and c.msgtype):
                    raise ValueError(f"metadata.yaml lists a topic with name {c.topic!r} and type "
                                     f"{c.msgtype!r}; both must be non-empty strings")
                t = topics.get(c.topic)
                if t is None:
                    qos = [_offered(q) for q in getattr(c.ext, "offered_qos_profiles", []) or []]
                    t = topics[c.topic] = BagTopic(c.topic, c.msgtype, 0, qos)
                t.count += int(c.msgcount)
            n = int(reader.message_count)
            # rosbags' end_time is one past the last message
            start, end = (int(reader.start_time), int(reader.end_time) - 1) if n else (0, 0)
        except Exception as exc:   # rosbags computes these lazily from metadata.yaml
            raise _read_error(Path(path), exc) from None
        return BagSummary(Path(path), topics, n, start, end, unlisted_files(path))


def _messages(path, topics: Iterable[str] | None, start_ns: int | None):
    """(reader, connection, log time, raw) of the selected topics, in log-time order."""
    wanted = None if topics is None else set(topics)
    with open_bag(path) as reader:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        messages = reader.messages(connections=conns, start=start_ns)
        while True:
            try:
                conn, t, raw = next(messages)
            except StopIteration:
                return
            except Exception as exc:   # a damaged chunk shows only when it is read
                raise _read_error(Path(path), exc) from None
            yield reader, conn, t, raw


def read_messages(path: str | os.PathLike, topics: Iterable[str] | None = None
                  ) -> Iterator[tuple[str, str, int, object]]:
    """The messages of a bag, deserialised, in log-time order.

    Args:
        path: a rosbag2 folder.
        topics: only these topics (None: all).

    Yields:
        ``(topic, msgtype, log_time_ns, message)`` (rosbags message objects).

    Raises:
        BagReadError: as :func:`open_bag`.
    """
    for reader, conn, t, raw in _messages(path, topics, None):
        yield conn.topic, conn.msgtype, t, reader.deserialize(raw, conn.msgtype)


def raw_messages(path: str | os.PathLike, topics: Iterable[str] | None = None,
                 start_ns: int | None = None) -> Iterator[tuple[str, int, bytes]]:
    """The messages of a bag as the CDR bytes that were recorded, in log-time order.

    Args:
        path: a rosbag2 folder.
        topics: only these topics (None: all).
        start_ns: only messages logged at or after this time.

    Yields:
        ``(topic, log_time_ns, raw CDR bytes)``.

    Raises:
        BagReadError: as :func:`open_bag`.
    """
    for _reader, conn, t, raw in _messages(path, topics, start_ns):
        yield conn.topic, t, bytes(raw)


def _split_index(path: Path) -> tuple:
    m = re.search(r"_(\d+)\.mcap$", path.name)
    return (int(m.group(1)) if m else -1, path.name)


def mcap_files(folder: str | os.PathLike) -> list[Path]:
    """The .mcap files of a bag folder in split order (<name>_0, <name>_1, ...)."""
    return sorted(Path(folder).glob("*.mcap"), key=_split_index)


__all__ = ["BagReadError", "check_bag_folder", "open_bag", "unlisted_files", "BagTopic", "BagSummary",
           "bag_summary", "read_messages", "raw_messages", "mcap_files"]

"""Writing rosbag2 bags (MCAP storage, CDR): one .mcap file (``McapFile``) and a whole one-file bag (``BagWriter``).

The recorder (s2l_tasks.recording) builds its split, crash-safe recordings on ``McapFile``; the
simulator's generator, ``s2l-track`` and the tests use ``BagWriter``.

Every file has the ``ros2`` profile, one ``ros2msg`` schema per type holding the complete message
definition as rosbag2 stores it (``definitions``), channels with message encoding ``cdr`` and
the metadata rosbag2 gives them (``offered_qos_profiles`` as YAML, ``topic_type_hash``), and
on close a ``rosbag2`` metadata record with the bag information, so the file alone can be
re-indexed. Chunks are uncompressed; ``flush()`` closes the open one (crash safety).

    with BagWriter("out/bag") as bag:             # refuses an existing folder
        bag.write("/s2l/trial/events", msg, log_time_ns)    # typestore message, type from S2L_TOPICS
        bag.write_raw("/s2l/bending/raw", cdr_bytes, log_time_ns)
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from ..topics import qos_policies
from .metadata import S2L_TOPICS, FileSummary, TopicInfo, bag_information, dump_yaml, write_metadata
from .qos import offered_qos, qos_dict
from .typestore import serialize

#: Default chunk size: large enough for bulk writing, small enough that a reader's chunk index
#: stays useful. The recorder closes its chunks earlier (by time, for crash safety).
CHUNK_BYTES = 4 << 20


class McapFile:
    """One .mcap file being written from raw CDR: ros2 profile, CDR channels, uncompressed chunks.

    Args:
        path: the file; it must not exist (a recording is never overwritten).
        chunk_size: a chunk closes when it reaches this many bytes (or on ``flush()``).
        library: the MCAP header's library field (who wrote the file).

    Raises:
        FileExistsError: ``path`` exists.
    """

    def __init__(self, path: str | os.PathLike, chunk_size: int = CHUNK_BYTES,
                 library: str = "s2l_common.bags"):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        try:
            self._stream = open(self.path, "xb")
        except FileExistsError:
            raise FileExistsError(f"{self.path} already exists; not overwriting it") from None
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library=library)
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
                {"offered_qos_profiles": dump_yaml(list(topic.qos)).strip(),   # "[]" when none
                 "topic_type_hash": topic.rihs01})
            self._channels[topic.name] = cid
            self._pending += len(topic.name) + 200  # channel record with its QoS text
        return cid

    def write(self, topic: TopicInfo, log_time_ns: int, data: bytes) -> None:
        """Append one message (raw CDR) of ``topic``, logged (and published) at ``log_time_ns``."""
        cid = self._channel(topic)
        self._writer.add_message(cid, log_time_ns, data, log_time_ns,
                                 sequence=self.summary.counts.get(topic.name, 0))
        self.summary.add(topic.name, log_time_ns)
        self._pending += len(data) + 31  # record overhead; chunks close at the chunk size anyway

    @property
    def size(self) -> int:
        """Bytes on disk plus those in the open chunk."""
        return self._stream.tell() + self._pending

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS (it survives a SIGKILL of this process)."""
        self._writer.flush()
        self._pending = 0

    def close(self, info: dict | None = None) -> FileSummary:
        """Finish the file (summary, footer), fsync it and return its summary.

        Args:
            info: the bag information (``metadata.bag_information``) to embed as the file's
                ``rosbag2`` metadata record; None for none.
        """
        self._writer.flush()
        if info is not None:
            self._writer.add_metadata("rosbag2", {"serialized_metadata": dump_yaml(info).strip()})
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        return self.summary


class BagWriter:
    """A one-file rosbag2 bag being written (context manager); metadata.yaml on close.

    Args:
        path: the bag folder to create (its parents are created; it must not exist).
        topics: topic -> type of the topics that may be written; defaults to ``S2L_TOPICS``.
            Their offered QoS is the topic table's. A topic appears in the bag with its first
            message.
        qos: topic -> QoS kind of the topic table ("stream", "latched", ...) for topics outside
            the table (e.g. derived plot topics), so that they too carry an offered QoS; a
            topic in neither gets none (``[]``).

    Raises:
        FileExistsError: the folder exists.
        ValueError: an unknown QoS kind.
    """

    def __init__(self, path: str | os.PathLike, topics: Mapping[str, str] | None = None,
                 qos: Mapping[str, str] | None = None):
        self._qos = {t: [qos_dict(*qos_policies(kind))] for t, kind in (qos or {}).items()}
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"bag folder {self.path} already exists; choose a new folder")
        self.path.mkdir(parents=True)
        self.topics = dict(S2L_TOPICS if topics is None else topics)
        self._infos: dict[str, TopicInfo] = {}
        self._file: McapFile | None = McapFile(self.path / f"{self.path.name}_0.mcap")
        self.summary: FileSummary = self._file.summary   # the same object after close

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return dict(self.summary.counts)

    def _topic(self, topic: str, msgtype: str | None) -> TopicInfo:
        info = self._infos.get(topic)
        if info is None:
            msgtype = msgtype or self.topics.get(topic)
            if msgtype is None:
                raise KeyError(f"unknown topic {topic!r}: give its type (topics={{...}} or msgtype=)")
            info = self._infos[topic] = TopicInfo(topic, msgtype, self._qos.get(topic) or offered_qos(topic))
        return info

    def write(self, topic: str, msg, log_time_ns: int, msgtype: str | None = None) -> None:
        """Serialise a typestore message and append it.

        Args:
            topic: the topic.
            msg: a message of the typestore (``typestore.make_msg``).
            log_time_ns: its log time [ns].
            msgtype: its type, for a topic outside ``topics``.
        """
        info = self._topic(topic, msgtype)
        self._file.write(info, int(log_time_ns), serialize(msg, info.type))

    def write_raw(self, topic: str, data: bytes, log_time_ns: int, msgtype: str | None = None) -> None:
        """Append already serialised CDR bytes (e.g. rclpy's) unchanged; arguments as :meth:`write`."""
        self._file.write(self._topic(topic, msgtype), int(log_time_ns), data)

    def close(self) -> None:
        """Finish the file and write metadata.yaml (idempotent)."""
        if self._file is None:
            return
        self._file.close(bag_information([self.summary], self._infos))
        self._file = None
        write_metadata(self.path, [self.summary], self._infos)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["CHUNK_BYTES", "McapFile", "BagWriter"]

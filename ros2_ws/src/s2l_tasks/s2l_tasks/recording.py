"""Recordings of the live graph (no rclpy): rosbag2 folders written from raw CDR, split by
size/duration and crash-safe; the recorder node (recorder_node.py) drives them.

    rec = Recording("bags/s2l_20261214_101500", max_bytes=512 << 20, max_duration_ns=600 * 10**9)
    rec.add_topic(TopicInfo("/s2l/bending/raw", "s2l_msgs/msg/SensorBlock", qos=[...]))
    rec.write("/s2l/bending/raw", log_time_ns, cdr_bytes)   # raw bytes, never deserialised
    rec.flush()                                              # closes the open chunk (crash safety)
    rec.split()                                              # next file: <name>_1.mcap
    rec.close()                                              # summary + metadata.yaml

    writer = BackgroundWriter(rec, flush_period_s=0.25)      # the recorder node uses this one:
    writer.put(topic, log_time_ns, data)                     # never blocks on disk

Layout (the same as every bag of the project, s2l_common.bags): a folder holding metadata.yaml
(version 9, storage_identifier mcap) and <folder>_0.mcap, <folder>_1.mcap, ... The files,
schemas (message definitions), channel QoS, hashes and metadata.yaml come from the bag layer
(``s2l_common.bags``: ``McapFile``, ``TopicInfo``, ``bag_information``); what is the recorder's
own is the splitting, the background writer thread and the flush period.

Crash safety: messages are collected in small uncompressed MCAP chunks and each chunk is closed
and handed to the OS at least every `flush_period_s` (<= 0.5 s). A SIGKILL therefore loses the
open chunk and whatever is still queued: at most ~flush_period_s of data (measured in
bench/bench_recorder.py). What the kill leaves is a file without summary/footer and no
metadata.yaml (or one listing only the files closed by earlier splits); `recovery.recover()`
reads each file sequentially up to the break and rewrites it as a complete file.
"""
from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path

from s2l_common.bags.metadata import FileSummary, TopicInfo, bag_information, write_metadata
from s2l_common.bags.writing import McapFile

LIBRARY = "s2l_tasks.recording"   # the MCAP header's writer
#: Upper bound of the chunk-close period: with it, a SIGKILL loses < 1 s (issue 6 item 3).
MAX_FLUSH_PERIOD_S = 0.5


class RecordingError(RuntimeError):
    """A bag cannot be written or recovered; the message names the path and the reason."""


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
        self.current = McapFile(self._file_path(0), library=LIBRARY)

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

    def split(self) -> Path | None:
        """Close the current file and continue in the next one; no-op on an empty file."""
        if self.current.summary.message_count == 0:
            return None
        self.closed_files.append(self.current.close(bag_information(self.files, self.topics)))
        self.current = McapFile(self._file_path(len(self.closed_files)), library=LIBRARY)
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
                 on_error: Callable[[str], None] | None = None):
        if not 0 < flush_period_s <= MAX_FLUSH_PERIOD_S:
            raise ValueError(f"flush_period_s must be in (0, {MAX_FLUSH_PERIOD_S}], got {flush_period_s}")
        self.recording = recording
        self.flush_period_s = flush_period_s
        self.error: str | None = None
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
                except Exception as exc:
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
            except Exception as exc:
                self._fail(exc)
        elif kind == "close":
            done, result = item[2], item[3]
            try:
                if self.error is None:
                    result.extend(self.recording.close())
                else:
                    self.recording.flush()
            except Exception as exc:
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
                    except Exception as exc:
                        self._fail(exc)
                next_flush = time.monotonic() + self.flush_period_s



"""A bag's sensing streams, collected into the window cutter's sample rings.

The messages of one stream (SensorBlocks of /s2l/bending/raw or MarkerFrames of
/s2l/camera/markers) are collected whole, put in sample-index order (a bag may log a block late)
and fed, one by one, through the same checks the live inference engine applies
(``windows.ingest_block`` / ``ingest_frame``) into one ring holding the whole stream. The
windows are then cut from it by ``windows.cut_window``, as live.

What only a recorded stream can be refused for is checked here, for the whole bag: channel names
or rate changing mid-stream (one trial set, one layout), stamps going backwards, blocks that
overlap (two sources on one topic).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from s2l_common.contract import stamp_to_ns

from ..sample_ring import SampleRing
from ..windows import BENDING, ingest_block, ingest_frame, rate_problem
from .errors import BagContentError, ChannelMismatchError


@dataclass
class Stream:
    """One sensing stream of one bag, held whole in a sample ring."""

    sensing: str
    topic: str
    ring: SampleRing
    unit: str = ""
    #: per dropped message: its first sample index and why (the window cutter names it too)
    dropped: list[tuple[int, str]] = field(default_factory=list)

    @property
    def channels(self) -> tuple[str, ...]:
        return self.ring.channels

    @property
    def sample_rate(self) -> float:
        return self.ring.rate

    @property
    def first_ns(self) -> int:
        """Stamp of the stream's first sample."""
        return int(self.ring.first_stamp_ns)


def frame_rate(stamps: np.ndarray, frames: np.ndarray, bag: Path) -> float:
    """The camera rate from the frame stamps (MarkerFrame carries none).

    Args:
        stamps: frame stamps [ns].
        frames: their frame indices.
        bag: the bag, for the error message.

    Returns:
        The least-squares slope of stamp over frame index as a rate, rounded to 0.01 Hz (the
        sim's 30 Hz grid alternates 33/34 ms steps, so a median step would say 30.3 Hz).

    Raises:
        BagContentError: too few frames, or stamps that do not increase.
    """
    if stamps.size < 3 or frames[-1] == frames[0]:
        raise BagContentError(f"bag {bag}: too few marker frames to determine the camera rate; "
                              "pass --camera-rate")
    slope = np.polyfit((frames - frames[0]).astype(np.float64), (stamps - stamps[0]).astype(np.float64), 1)[0]
    if not slope > 0:
        raise BagContentError(f"bag {bag}: marker frame stamps do not increase; pass --camera-rate")
    return round(1e9 / slope, 2)


class StreamCollector:
    """The messages of one sensing stream of one bag, until :meth:`finish` makes the Stream.

    Args:
        sensing: "bending" (SensorBlocks) or "camera" (MarkerFrames).
        topic: the topic, for messages.
        bag: the bag, for messages.
    """

    def __init__(self, sensing: str, topic: str, bag: Path):
        self.sensing, self.topic, self.bag = sensing, topic, bag
        self.layout: tuple | None = None     # channel names and rate (or marker ids)
        self.unit = ""
        self.msgs: list[Any] = []

    def add(self, msg: Any) -> None:
        """One SensorBlock / MarkerFrame, in log order.

        Raises:
            ChannelMismatchError: its channels (marker ids) or rate differ from the stream's.
        """
        if self.sensing == BENDING:
            names, rate = tuple(msg.channel_names), float(msg.sample_rate_hz)
            rate = None if rate_problem(rate) else rate  # a bad rate: the cutter drops the block
            if self.layout is None or self.layout[1] is None:
                self.layout, self.unit = (names, rate), msg.unit
            elif names != self.layout[0] or rate is not None and rate != self.layout[1]:
                raise ChannelMismatchError(
                    f"bag {self.bag}: {self.topic} changes its channels or rate mid-stream (block at "
                    f"sample {msg.first_sample_index}); split the recording where the acquisition was "
                    "reconfigured")
        else:
            ids = tuple(msg.marker_ids)
            if self.layout is None:
                self.layout = (ids,)
            elif ids and ids != self.layout[0]:
                raise ChannelMismatchError(f"bag {self.bag}: marker ids change mid-stream at frame "
                                           f"{msg.frame_index}; re-assign ids once per recording")
        self.msgs.append(msg)

    def _first(self, msg: Any) -> int:
        return int(msg.first_sample_index if self.sensing == BENDING else msg.frame_index)

    def _rows(self, msg: Any) -> int:
        """Samples a message stores if its header is consistent, else 0 (it is only noted)."""
        if self.sensing == BENDING:
            n, channels = int(msg.num_samples), len(msg.channel_names)
            rate = float(msg.sample_rate_hz)
            ok = channels and not rate_problem(rate) and len(msg.data) == n * channels
            return n if ok else 0
        ids = len(msg.marker_ids)
        return 1 if ids and len(msg.xy) == 2 * ids and len(msg.visible) == ids else 0

    def _capacity(self, msgs: list[Any], firsts: np.ndarray, camera_rate: float | None) -> int:
        """A ring size that holds the whole stream: the index span of its storable messages."""
        rows = np.fromiter((self._rows(m) for m in msgs), np.int64, len(msgs))
        used = rows > 0
        if not used.any():
            return 1
        span = int((firsts[used] + rows[used]).max() - firsts[used].min())
        present = int(rows.sum())
        rate = camera_rate if camera_rate is not None else (self.layout[1] or 1000.0)
        # A corrupt counter (a jump by billions) must not allocate a ring for it.
        if span > 2 * present + 3600 * rate:
            jump = int(np.diff(firsts[used]).argmax())
            raise BagContentError(
                f"bag {self.bag}: {self.topic}'s sample counter spans {span} samples but only {present} "
                f"were recorded (it jumps from {firsts[used][jump]} to {firsts[used][jump + 1]}); "
                "the counter is corrupt, re-record or split the bag")
        return max(1, span)

    def finish(self, camera_rate: float | None) -> Stream:
        """The stream, every message fed through the window cutter's checks into one ring.

        Args:
            camera_rate: the camera rate [Hz]; None measures it (:func:`frame_rate`).

        Raises:
            BagContentError: no messages, stamps going backwards, overlapping blocks, too few
                frames to measure the camera rate.
        """
        if not self.msgs:
            raise BagContentError(f"bag {self.bag}: topic {self.topic} has no messages; record the "
                                  f"{self.sensing} stream or choose another --sensing")
        firsts = np.fromiter((self._first(m) for m in self.msgs), np.int64, len(self.msgs))
        order = np.argsort(firsts, kind="stable")   # a block logged late goes back in its place
        msgs = [self.msgs[i] for i in order] if not np.array_equal(order, np.arange(order.size)) else self.msgs
        firsts = firsts[order]
        stamps = np.fromiter((stamp_to_ns(m.header.stamp) for m in msgs), np.int64, len(msgs))
        if (np.diff(stamps) < 0).any():
            k = int(np.flatnonzero(np.diff(stamps) < 0)[0])
            raise BagContentError(f"bag {self.bag}: {self.topic} stamps go backwards at sample counter "
                                  f"{firsts[k + 1]}; the stream's clock is inconsistent")
        rate = None if self.sensing == BENDING else (
            camera_rate if camera_rate is not None else frame_rate(stamps, firsts, self.bag))
        ring = SampleRing(self.sensing, capacity=self._capacity(msgs, firsts, rate))
        stream = Stream(self.sensing, self.topic, ring, self.unit)
        for m in msgs:
            done = ingest_block(ring, m) if rate is None else ingest_frame(ring, m, rate)
            if done.note:   # in index order only an overlap can move the index back
                raise BagContentError(f"bag {self.bag}: {self.topic} messages overlap at sample counter "
                                      f"{self._first(m)} ({done.note}); two sources on one topic?")
            if done.dropped:
                stream.dropped.append((self._first(m), done.dropped))
        if ring.empty:
            raise BagContentError(f"bag {self.bag}: no usable message on {self.topic} (every one was "
                                  f"dropped, e.g. {stream.dropped[0][1]})")
        return stream


__all__ = ["Stream", "StreamCollector", "frame_rate"]

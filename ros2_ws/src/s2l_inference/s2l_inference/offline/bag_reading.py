"""One bag read for training: its trials' events (grouped by trial id) and its sensing streams.

The bag is opened through the project's bag layer (``s2l_common.bags``); the streams go through
the window cutter's checks into sample rings (``bag_streams``); nothing is cut here.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from s2l_common.bags.digest import bag_digest
from s2l_common.bags.reading import BagReadError, bag_summary, read_messages
from s2l_common.contract import stamp_to_ns, trial_event_name
from s2l_common.labels import label_value

from .bag_streams import Stream, StreamCollector
from .errors import BagContentError

EVENTS_TOPIC = "/s2l/trial/events"
SENSING_TOPICS = {"bending": "/s2l/bending/raw", "camera": "/s2l/camera/markers"}


@dataclass
class BagInfo:
    """A bag as the s2l-train report lists it."""

    path: str
    name: str
    sha256: str
    size_bytes: int
    topics: dict[str, int]
    n_trials: int = 0


@dataclass
class EventTrial:
    """The TrialEvents of one trial id in one bag: event stamps by kind name and their metadata."""

    trial_id: str
    order: int                                   # position of its first event in the bag
    events: dict[str, int] = field(default_factory=dict)    # kind name -> first stamp [ns]
    container: str = ""
    payload_mass_g: float | None = None
    label: Any = None
    detail: str = ""

    def add(self, msg: Any) -> None:
        """One more TrialEvent of this trial (the first of each kind counts)."""
        self.events.setdefault(trial_event_name(msg.kind), stamp_to_ns(msg.header.stamp))
        if msg.container:
            self.container = msg.container
        m = float(msg.payload_mass_g)
        if math.isfinite(m):
            self.payload_mass_g = m
        if msg.label:
            self.label = label_value(msg.label)
        if msg.detail:
            self.detail = msg.detail


@dataclass
class BagContent:
    """What :func:`read_bag` found: the bag, its trials in event order, its streams."""

    info: BagInfo
    trials: list[EventTrial]
    streams: dict[str, Stream]


def _topic_counts(path: Path) -> dict[str, int]:
    try:
        return {name: t.count for name, t in bag_summary(path).topics.items()}
    except BagReadError as exc:
        raise BagContentError(str(exc)) from None


def read_bag(path: Path, sensings: Sequence[str], camera_rate: float | None,
             progress: Callable[[int], None] | None = None) -> BagContent:
    """Read a bag's trial events and the streams of ``sensings``.

    Args:
        path: the rosbag2 folder.
        sensings: "bending" and/or "camera".
        camera_rate: the camera rate [Hz]; None measures it from the frame stamps.
        progress: called with the number of messages read since the last call.

    Returns:
        The bag's info (with its SHA-256), its trials in the order of their first event, and
        one Stream per sensing.

    Raises:
        BagContentError: missing or unreadable bag, no events or no messages on a needed topic,
            or a stream the window cutter cannot hold (see ``bag_streams``).
        ChannelMismatchError: a stream changes its layout mid-bag.
    """
    if not path.exists():
        raise BagContentError(f"bag {path} does not exist; give a rosbag2 folder (metadata.yaml + .mcap)")
    topics = _topic_counts(path)
    needed = [EVENTS_TOPIC] + [SENSING_TOPICS[s] for s in sensings]
    missing = [t for t in needed if topics.get(t, 0) == 0]
    if missing:
        hint = ("record the sequencer's trial events (or write them when generating)"
                if EVENTS_TOPIC in missing else "choose a --sensing whose topic the bag has")
        raise BagContentError(
            f"bag {path} has no messages on {', '.join(missing)} (it has: "
            f"{', '.join(f'{t} ({n})' for t, n in sorted(topics.items())) or 'nothing'}); {hint}")
    collectors = {SENSING_TOPICS[s]: StreamCollector(s, SENSING_TOPICS[s], path) for s in sensings}
    trials: dict[str, EventTrial] = {}
    done = 0
    try:
        for topic, _type, _t, msg in read_messages(path, needed):
            if topic == EVENTS_TOPIC:
                tr = trials.get(msg.trial_id)
                if tr is None:
                    tr = trials[msg.trial_id] = EventTrial(msg.trial_id, len(trials))
                tr.add(msg)
            else:
                collectors[topic].add(msg)
            done += 1
            if progress is not None and done % 2000 == 0:
                progress(2000)
    except BagReadError as exc:
        raise BagContentError(str(exc)) from None
    if progress is not None:
        progress(done % 2000)
    streams = {c.sensing: c.finish(camera_rate) for c in collectors.values()}
    sha, size = bag_digest(path)
    info = BagInfo(str(path), path.name, sha, size, topics)
    return BagContent(info, sorted(trials.values(), key=lambda t: t.order), streams)


def count_messages(paths: Sequence[Path], sensings: Sequence[str]) -> int:
    """Messages on the events and sensing topics of the bags (for a progress bar); unreadable
    bags count 0 (read_bag reports them with the reason)."""
    want = {EVENTS_TOPIC, *(SENSING_TOPICS[s] for s in sensings)}
    total = 0
    for p in paths:
        try:
            total += sum(t.count for name, t in bag_summary(p).topics.items() if name in want)
        except BagReadError:
            pass
    return total


__all__ = ["EVENTS_TOPIC", "SENSING_TOPICS", "BagInfo", "EventTrial", "BagContent", "read_bag",
           "count_messages"]

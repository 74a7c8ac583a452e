"""Replay timing and selection of a bag (no rclpy): which messages, in which order, when.

    replay = BagReplay("bags/run1", topics=["/s2l/bending/raw"], start_offset_s=2.0)
    play(replay, publish=lambda topic, t_ns, raw: ..., publish_clock=lambda t_ns: ...,
         rate=1.0, loop=False)

Messages come in log-time order (the bag layer, s2l_common.bags, over every file of the rosbag2
folder) as the raw CDR bytes that were recorded, so they keep their original header stamps. The
n-th message is due at wall time  start + (t_n - t_first) / rate;  rate 0 publishes as fast as
possible.
/clock follows the bag's log time: each message is preceded by a clock tick at its log time,
and while waiting between messages the clock advances every clock_period_s (interpolated), so
use_sim_time timers downstream run as they did live.
"""
from __future__ import annotations

import importlib
import os
import re
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from s2l_common.bags.reading import BagReadError, BagTopic, bag_summary, raw_messages


class PlaybackError(ValueError):
    """The bag cannot be played as asked (missing, unreadable, unknown topic, ...)."""


#: The interface packages message classes are taken from: those the project's package.xml files
#: depend on (s2l_msgs and its dependencies, and what the nodes use). A type name comes from a
#: bag or the graph, so it must not choose which module is imported: anything else is refused.
INTERFACE_PACKAGES = frozenset({
    "s2l_msgs", "std_msgs", "geometry_msgs", "sensor_msgs", "trajectory_msgs", "diagnostic_msgs",
    "rosgraph_msgs", "action_msgs", "unique_identifier_msgs", "builtin_interfaces", "rcl_interfaces",
    "std_srvs",
})
#: What a topic can carry: messages, and the messages of an action (its ``_action/...`` topics).
TOPIC_KINDS = ("msg", "action")
_TYPE_NAME = re.compile(r"([a-z][a-z0-9_]*)/([a-z]+)/([A-Z][A-Za-z0-9_]*)")


class MessageTypeError(ValueError):
    """A type name that is not resolved to a message class; the message says why."""


def message_class(type_name: str):
    """The generated (rclpy) message class of a ROS type name from a known interface package.

    Args:
        type_name: e.g. ``"s2l_msgs/msg/SensorBlock"``, or a message of an action such as
            ``"s2l_msgs/action/Regrasp_FeedbackMessage"`` (what its ``_action/feedback`` topic
            carries).

    Returns:
        The class.

    Raises:
        MessageTypeError: not a ROS message type name, a package outside
            ``INTERFACE_PACKAGES``, or the package or type is not installed.
    """
    m = _TYPE_NAME.fullmatch(type_name)
    if m is None:
        raise MessageTypeError(f"{type_name!r} is not a ROS message type name like pkg/msg/Type")
    pkg, kind, name = m.groups()
    if pkg not in INTERFACE_PACKAGES or kind not in TOPIC_KINDS:
        what = f"package {pkg}" if pkg not in INTERFACE_PACKAGES else f"kind {kind!r}"
        raise MessageTypeError(f"type {type_name}: {what} is not one that messages are taken from (known: "
                               f"{', '.join(sorted(INTERFACE_PACKAGES))}; kinds {', '.join(TOPIC_KINDS)})")
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
        if kind == "action" and "_" in name and not hasattr(module, name):
            # the messages of an action (Regrasp_Goal, Regrasp_FeedbackMessage, ...) live in the
            # generated module of the action (s2l_msgs.action._regrasp), not in the package's namespace
            action = getattr(module, name.split("_", 1)[0])
            module = importlib.import_module(action.__module__)
        cls = getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise MessageTypeError(f"type {type_name} is not installed ({exc}); build the workspace "
                               "(make build)") from None
    if not hasattr(cls, "get_fields_and_field_types"):   # a generated message class has it
        raise MessageTypeError(f"type {type_name}: {pkg}.{kind}.{name} is not a message class")
    return cls


class BagReplay:
    """A bag folder opened for replay; `messages()` can be iterated again for each loop.

    Args:
        path: the rosbag2 folder.
        topics: play only these (None or empty: all).
        start_offset_s: skip this much of the bag's start (counted from its first message on
            any topic).

    Raises:
        PlaybackError: not a readable bag, unknown topics, or the offset is past its end.
    """

    def __init__(self, path: str | os.PathLike, topics: Iterable[str] | None = None,
                 start_offset_s: float = 0.0):
        self.path = Path(path)
        if start_offset_s < 0:
            raise PlaybackError(f"start_offset_s must be >= 0, got {start_offset_s}")
        try:
            summary = bag_summary(self.path)
        except BagReadError as exc:
            raise PlaybackError(str(exc)) from None
        self.start_ns, self.end_ns = summary.start_ns, summary.end_ns
        #: why part of the folder is not played ("" when all of it is): unlisted .mcap files
        self.warning = summary.unlisted_warning()
        wanted = [t for t in (topics or []) if t]
        unknown = sorted(set(wanted) - set(summary.topics))
        if unknown:
            raise PlaybackError(f"topics {unknown} are not in {self.path}; it has {sorted(summary.topics)}")
        #: name -> BagTopic (type, count, recorded offered QoS) of the topics played
        self.topics: dict[str, BagTopic] = {n: t for n, t in summary.topics.items()
                                            if not wanted or n in wanted}
        self.first_ns = self.start_ns + int(round(start_offset_s * 1e9))
        if summary.message_count == 0 or self.first_ns > self.end_ns:
            raise PlaybackError(f"start_offset_s={start_offset_s} is past the end of {self.path} "
                                f"({summary.duration_ns * 1e-9:.3f} s long)")

    def messages(self) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log_time_ns, raw CDR) in log-time order, from start + start_offset_s."""
        return raw_messages(self.path, self.topics, start_ns=self.first_ns)


def play(replay: BagReplay, publish: Callable[[str, int, bytes], None],
         publish_clock: Callable[[int], None] | None = None, rate: float = 1.0,
         loop: bool = False, clock_period_s: float = 0.01,
         now: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
         should_stop: Callable[[], bool] = lambda: False) -> int:
    """Publish the bag with its timing; returns the number of messages published.

    rate > 0 scales the inter-message intervals by 1/rate; rate == 0 is as fast as possible."""
    if rate < 0:
        raise PlaybackError(f"rate must be >= 0, got {rate}")
    published = 0
    while True:
        wall0 = now()
        for topic, t_ns, raw in replay.messages():
            if should_stop():
                return published
            if rate > 0:
                due = wall0 + (t_ns - replay.first_ns) * 1e-9 / rate
                while True:
                    remaining = due - now()
                    if remaining <= 0:
                        break
                    if publish_clock is not None and remaining > clock_period_s:
                        sleep(clock_period_s)
                        bag_now = replay.first_ns + int((now() - wall0) * rate * 1e9)
                        publish_clock(min(bag_now, t_ns))
                    else:
                        sleep(remaining)
                    if should_stop():
                        return published
            if publish_clock is not None:
                publish_clock(t_ns)
            publish(topic, t_ns, raw)
            published += 1
        if not loop or should_stop():
            return published

"""s2l-topic: look at the graph's topics from a shell (what `ros2 topic` does, with rclpy alone).

    s2l-topic list                          every topic in the graph: type, publishers, subscribers,
                                            the topic table's QoS kind and nominal rate
    s2l-topic echo /s2l/task/state          print messages (YAML-like; long arrays shortened)
    s2l-topic echo /s2l/com/estimate -n 1   one message, then exit
    s2l-topic hz /s2l/bending/raw           message rate every second (Ctrl-C ends)
    s2l-topic hz /s2l/bending/raw --duration 5

hz times each message by when its publisher sent it (the DDS source timestamp), so a busy shell
process does not distort the rate. echo and hz subscribe with the topic table's QoS (latched
topics transient local, so the last state and estimate print at once); other topics with what
their publishers offer. Works on the PyPI setup and on a full ROS install.

Exit status: 0 done, 1 the topic is not in the graph or nothing arrived in time (the message says
what to start), 2 bad options.
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

from .collect_cli import _Parser, _positive
from .goal_client import START_HINT, client_node, spin_until
from .playback import message_class


def _count(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return int(text)


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="s2l-topic", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="the graph's topics")
    p.add_argument("--wait", type=_positive, default=3.0,
                   help="discovery time before listing [s] (default 3; DDS discovery takes seconds)")
    for name, help_text in (("echo", "print a topic's messages"), ("hz", "a topic's message rate")):
        p = sub.add_parser(name, help=help_text)
        p.add_argument("topic")
        p.add_argument("--wait", type=_positive, default=10.0,
                       help="longest wait for the topic to appear in the graph [s] (default 10)")
    echo = sub.choices["echo"]
    echo.add_argument("-n", "--count", type=_count, default=None, help="exit after this many messages")
    echo.add_argument("--max-array", type=int, default=12,
                      help="print at most this many items of an array (default 12)")
    echo.add_argument("--timeout", type=_positive, default=None, help="give up when no message came in this time [s]")
    hz = sub.choices["hz"]
    hz.add_argument("--window", type=_count, default=100, help="messages averaged over (default 100)")
    hz.add_argument("--duration", type=_positive, default=None, help="measure this long, print once, exit [s]")
    return ap


# ------------------------------------------------------------------------------ printing messages
def message_dict(msg: Any, max_array: int = 12) -> Any:
    """A generated ROS message as plain data (nested dicts), arrays longer than ``max_array``
    shortened to their first items plus a count."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: message_dict(getattr(msg, name), max_array) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple, np.ndarray)) or type(msg).__name__ == "array":
        items = list(msg)
        out = [message_dict(v, max_array) for v in items[:max_array]]
        if len(items) > max_array:
            out.append(f"... ({len(items)} items)")
        return out
    if isinstance(msg, (np.floating, np.integer, np.bool_)):
        return msg.item()
    if isinstance(msg, bytes):
        return list(msg[:max_array]) + ([f"... ({len(msg)} bytes)"] if len(msg) > max_array else [])
    return msg


def message_text(msg: Any, max_array: int = 12) -> str:
    """YAML text of a message (``message_dict``)."""
    import yaml

    return yaml.safe_dump(message_dict(msg, max_array), sort_keys=False, default_flow_style=None, width=110)


# ------------------------------------------------------------------------------ the graph
def _types(node) -> dict:
    return {name: types for name, types in node.get_topic_names_and_types()}


def _qos_for(node, topic: str):
    """The topic table's QoS, else one compatible with every publisher's offer."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from s2l_common.topics import CLOCK, DIAGNOSTICS, TOPICS, qos_profile

    if topic in TOPICS or topic in (DIAGNOSTICS.name, CLOCK.name):
        return qos_profile(topic)
    offers = [i.qos_profile for i in node.get_publishers_info_by_topic(topic)]
    reliable = offers and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    latched = offers and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers)
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _find(node, executor, topic: str, wait: float):
    """The message class of a topic once it is in the graph."""
    found = spin_until(executor, lambda: topic in _types(node), wait)
    if not found:
        known = sorted(_types(node))
        raise LookupError(f"topic {topic} is not in the graph after {wait:g} s "
                          f"(it has: {', '.join(known) or 'nothing'}); " + START_HINT)
    try:
        return message_class(_types(node)[topic][0])
    except ValueError as exc:   # MessageTypeError: a type messages are not taken from
        raise LookupError(f"cannot subscribe to {topic}: {exc}") from None


def cmd_list(a, node, executor) -> int:
    from s2l_common.topics import CLOCK, DIAGNOSTICS, TOPICS

    table = {**TOPICS, DIAGNOSTICS.name: DIAGNOSTICS, CLOCK.name: CLOCK}
    executor.spin_once(timeout_sec=0.0)
    spin_until(executor, lambda: False, a.wait)
    topics = _types(node)
    if not topics:
        print(f"s2l-topic: no topics in the graph after {a.wait:g} s; {START_HINT}", file=sys.stderr)
        return 1
    print(f"{'topic':<34} {'type':<40} {'pub':>3} {'sub':>3}  {'QoS':<8} rate")
    for name in sorted(topics):
        t = table.get(name)
        pubs = len(node.get_publishers_info_by_topic(name))
        subs = len([i for i in node.get_subscriptions_info_by_topic(name) if i.node_name != node.get_name()])
        print(f"{name:<34} {', '.join(topics[name]):<40} {pubs:>3} {subs:>3}  {t.qos if t else '-':<8} "
              f"{t.rate if t else ''}")
    return 0


def cmd_echo(a, node, executor) -> int:
    cls = _find(node, executor, a.topic, a.wait)
    got: list = []
    node.create_subscription(cls, a.topic, got.append, _qos_for(node, a.topic))
    printed = 0
    last = time.monotonic()
    while a.count is None or printed < a.count:
        executor.spin_once(timeout_sec=0.1)
        while got and (a.count is None or printed < a.count):
            print(message_text(got.pop(0), a.max_array) + "---", flush=True)
            printed += 1
            last = time.monotonic()
        if a.timeout is not None and time.monotonic() - last > a.timeout:
            print(f"s2l-topic: no message on {a.topic} for {a.timeout:g} s", file=sys.stderr)
            return 1
    return 0


def rate_line(stamps: list) -> str:
    """'average rate: 50.012 Hz  min 0.019 s max 0.021 s std 0.0004 s window 100' of send times [s]."""
    if len(stamps) < 2:
        return "no rate yet (fewer than 2 messages)"
    dt = np.diff(np.asarray(stamps))
    return (f"average rate: {1.0 / dt.mean():.3f} Hz  min {dt.min():.4f} s max {dt.max():.4f} s "
            f"std {dt.std():.5f} s window {len(stamps)}")


def cmd_hz(a, node, executor) -> int:
    cls = _find(node, executor, a.topic, a.wait)
    stamps: list = []

    def on_message(_msg, info: dict) -> None:
        # when the publisher sent it (DDS source timestamp), not when this process got to it: a
        # busy s2l-topic process (its callbacks and its middleware threads alike) takes a queue
        # in one burst, which would show as a rate the topic never had
        stamps.append((info.get("source_timestamp") or time.time_ns()) * 1e-9)

    node.create_subscription(cls, a.topic, on_message, _qos_for(node, a.topic), raw=True)
    start = time.monotonic()
    next_print = start + 1.0
    while True:
        executor.spin_once(timeout_sec=0.05)
        del stamps[:-a.window]
        now = time.monotonic()
        if a.duration is not None and now - start >= a.duration:
            if len(stamps) < 2:
                print(f"s2l-topic: fewer than 2 messages on {a.topic} in {a.duration:g} s", file=sys.stderr)
                return 1
            print(rate_line(stamps), flush=True)
            return 0
        if a.duration is None and now >= next_print:
            next_print += 1.0
            print(rate_line(stamps), flush=True)


def main(argv=None) -> int:
    a = build_parser().parse_args(argv)
    command = {"list": cmd_list, "echo": cmd_echo, "hz": cmd_hz}[a.command]
    try:
        with client_node("s2l_topic") as (node, executor):
            return command(a, node, executor)
    except LookupError as exc:
        print(f"s2l-topic: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0


if __name__ == "__main__":
    raise SystemExit(main())

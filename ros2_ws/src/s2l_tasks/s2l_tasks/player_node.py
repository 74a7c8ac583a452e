"""player: republish a bag with its original timing, and /clock for use_sim_time.

    ros2 run s2l_tasks player --ros-args -p bag:=bags/s2l_20261214_101500
    ros2 run s2l_tasks player --ros-args -p bag:=BAG -p rate:=2.0 -p loop:=true \\
        -p "topics:=['/s2l/bending/raw','/s2l/trial/events']" -p start_offset_s:=3.0
    ros2 run s2l_tasks player --ros-args -p bag:=BAG -p "wait_for_subscribers:=['/s2l/bending/raw']"

The recorded CDR bytes are published unchanged with the bag's types (so header stamps are the
original ones) and the topic table's QoS (latched topics stay transient local); topics outside
the table get the QoS recorded in the bag. /clock (rosgraph_msgs/Clock) follows the bag's log
time, so nodes started with use_sim_time:=true see the recording's time line and cannot tell a
replay from the live rig. The process exits with status 0 at the end of the bag (unless loop or
exit_at_end:=false). While playing, the node does not serve parameter requests (the replay loop
owns the executor's thread; timing is kept by sleeping, not by timers).
"""
from __future__ import annotations

import time

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from s2l_common.bags.qos import profile_from_offered
from s2l_common.bags.reading import BagReadError
from s2l_common.contract import set_stamp
from s2l_common.node_main import StartupError, run_node
from s2l_common.params import Param, ParamSchema
from s2l_common.topics import CLOCK, DIAGNOSTICS, TOPICS, qos_profile

from .playback import BagReplay, PlaybackError, message_class, play

PARAMS = ParamSchema(
    Param("bag", "", "rosbag2 folder to play (recorded, recovered or from s2l-sim generate)",
          read_only=True, check=lambda v: None if v else "give the bag folder: -p bag:=PATH"),
    Param("rate", 1.0, "playback speed factor; 0 = as fast as possible", min=0.0, max=1000.0,
          read_only=True),
    Param("loop", False, "start again at the end of the bag", read_only=True),
    Param("start_offset_s", 0.0, "skip this much of the bag's start [s]", min=0.0, max=1e7,
          read_only=True),
    Param("topics", [], "topics to play; [] = all", read_only=True),
    Param("publish_clock", True, "publish /clock from the bag's log time", read_only=True),
    Param("clock_rate_hz", 100.0, "/clock rate between messages", min=1.0, max=1000.0, read_only=True),
    Param("wait_for_subscribers", [], "topics that must each have >= 1 subscriber before playing "
          "starts (no first messages lost to discovery); [] = start at once", read_only=True),
    Param("wait_timeout_s", 30.0, "give up (exit status 2) when wait_for_subscribers is not met in "
          "this time", min=0.0, max=3600.0, read_only=True),
    Param("exit_at_end", True, "end the process (status 0) when the bag is done", read_only=True),
)


class Player(Node):
    def __init__(self):
        super().__init__("player")
        self.p = PARAMS.declare(self)
        try:
            self.replay = BagReplay(self.p.bag, [t for t in self.p.topics if t], self.p.start_offset_s)
        except PlaybackError as exc:
            raise StartupError(str(exc)) from None
        if self.replay.warning:
            self.get_logger().warning(self.replay.warning)
        self.publishers_by_topic = {}
        for name, topic in self.replay.topics.items():
            if name == CLOCK.name and self.p.publish_clock:
                continue  # a recorded /clock would fight the one we generate
            known = TOPICS.get(name) or (DIAGNOSTICS if name == DIAGNOSTICS.name else None)
            # the table's QoS, else the first profile the bag recorded, else the table's 'stream'
            qos = qos_profile(name) if known else (profile_from_offered(topic.qos[0]) if topic.qos
                                                   else qos_profile("stream"))
            try:
                msg_class = message_class(topic.type)
            except (ImportError, AttributeError, ValueError) as exc:
                raise StartupError(f"cannot publish {name}: type {topic.type} not available ({exc})") from None
            self.publishers_by_topic[name] = self.create_publisher(msg_class, name, qos)
        self.clock_pub = self.create_publisher(Clock, CLOCK.name, qos_profile(CLOCK.name)) \
            if self.p.publish_clock else None
        self._clock_msg = Clock()
        self.get_logger().info(
            f"playing {self.replay.path} ({len(self.publishers_by_topic)} topics, rate {self.p.rate:g}"
            f"{', loop' if self.p.loop else ''})")
        # A one-shot timer: the replay runs inside the executor, so Ctrl-C ends it cleanly.
        self._start_timer = self.create_timer(0.0, self.run)

    def _wait_for_subscribers(self) -> None:
        wanted = [t for t in self.p.wait_for_subscribers if t]
        deadline = time.monotonic() + self.p.wait_timeout_s
        for name in wanted:
            pub = self.publishers_by_topic.get(name) or (self.clock_pub if name == CLOCK.name else None)
            if pub is None:
                raise StartupError(f"wait_for_subscribers: {name} is not played from {self.replay.path}")
            while pub.get_subscription_count() == 0:
                if time.monotonic() > deadline:
                    raise StartupError(f"no subscriber on {name} within {self.p.wait_timeout_s:g} s")
                time.sleep(0.01)  # discovery runs in the DDS threads; nothing to spin here

    def publish(self, topic: str, _t_ns: int, raw: bytes) -> None:
        self.publishers_by_topic[topic].publish(raw)

    def publish_clock(self, t_ns: int) -> None:
        set_stamp(self._clock_msg.clock, t_ns)
        self.clock_pub.publish(self._clock_msg)

    def run(self) -> None:
        self._start_timer.cancel()
        self._wait_for_subscribers()
        t0 = time.monotonic()
        try:
            count = play(self.replay, self.publish, self.publish_clock if self.clock_pub else None,
                         rate=self.p.rate, loop=self.p.loop, clock_period_s=1.0 / self.p.clock_rate_hz)
        except BagReadError as exc:   # a damaged chunk shows only when it is reached
            self.get_logger().error(f"stopped playing: {exc}")
            raise SystemExit(1) from None
        # Reliable subscribers get the tail of the bag before the process goes away.
        for pub in self.publishers_by_topic.values():
            if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                pub.wait_for_all_acked(Duration(seconds=5.0))
        self.get_logger().info(f"played {count} messages in {time.monotonic() - t0:.2f} s")
        if self.p.exit_at_end:
            raise SystemExit(0)


def main(args=None):
    return run_node(Player, args)


if __name__ == "__main__":
    raise SystemExit(main())

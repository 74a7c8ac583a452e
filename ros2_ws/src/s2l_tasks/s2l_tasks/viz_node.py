"""s2l_viz: the live view — a Foxglove WebSocket server (foxglove-sdk) fed from the graph.

    ros2 run s2l_tasks s2l_viz --ros-args -p port:=8765
    # Foxglove: Open connection -> Foxglove WebSocket -> ws://localhost:8765, then import the
    # layout docs/foxglove/s2l_layout.json

What it serves is in s2l_tasks/viz.py: every topic of the topic table and /diagnostics forwarded
as received (CDR with rosbag2's definitions), one Float64 series per gauge channel
(/s2l/bending/ch/<channel>, decimated to `gauge_rate_hz`), the tracked markers as an
ImageMarker over the camera image, and the decision (ȳ against the target cells, with the
margin) as JSON on /s2l/viz/decision.

The gauge series of `gauge_channels` are advertised before the server starts (foxglove-sdk 0.30.3
can lose a client's subscription to a channel created while that client connects); a stream's other
channels are advertised with its first block.

It never slows the graph: the streams are subscribed best effort (keep last 5), the per-event
latched topics (trial events, estimate, task state) reliable transient-local keep-last, which a
publisher never waits for; every message is only handed to the server's per-client queues (a slow
client loses its oldest messages, foxglove-sdk's backlog), and the gauge series are only computed
while a client subscribes to one.
"""
from __future__ import annotations

import ipaddress
import re
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from s2l_common.node_main import StartupError, run_node
from s2l_common.params import Param, ParamSchema
from s2l_common.topics import DIAGNOSTICS, TOPICS
from s2l_msgs.msg import ComEstimate, MarkerFrame, SensorBlock

from .bag_export import channel_topic
from .playback import message_class
from .viz import (
    DECISION_SCHEMA,
    DECISION_TOPIC,
    DEFAULT_CHANNELS,
    IMAGE_MARKER,
    MARKER_POINTS_TOPIC,
    GaugeDecimator,
    Throttle,
    block_samples,
    channel_names,
    decision_json,
    marker_points,
    ros_schema,
)

BENDING, MARKERS, ESTIMATE, IMAGE = ("/s2l/bending/raw", "/s2l/camera/markers", "/s2l/com/estimate",
                                     "/s2l/camera/image_raw")
_HOSTNAME = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
                       r"(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$")


def _host_ok(value: str):
    try:
        ipaddress.ip_address(value)
        return None
    except ValueError:
        pass
    return None if _HOSTNAME.match(value) else "not an IP address or host name (e.g. 127.0.0.1, 0.0.0.0, localhost)"


def _channels_ok(value: str):
    try:
        channel_names(value)
    except ValueError as exc:
        return str(exc)
    return None


PARAMS = ParamSchema(
    Param("port", 8765, "TCP port of the Foxglove WebSocket server (0: any free port, logged)", min=0, max=65535,
          read_only=True),
    Param("host", "127.0.0.1", "address to listen on: 127.0.0.1 for this machine only, 0.0.0.0 for every "
          "interface (Foxglove on another computer)", read_only=True, check=_host_ok),
    Param("gauge_rate_hz", 100.0, "samples per second served per gauge channel (/s2l/bending/ch/*); at or above "
          "the DAQ rate every sample", min=1.0, max=100000.0, read_only=True),
    Param("gauge_channels", ",".join(DEFAULT_CHANNELS), "gauge channel names whose series are advertised at "
          "start (a range like ai0:11 or a comma list, as daq_driver's channels); others appear with their "
          "first block", read_only=True, check=_channels_ok),
    Param("image_rate_hz", 10.0, "camera images forwarded per second (0: none)", min=0.0, max=100.0, read_only=True),
)

STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class VizNode(Node):
    def __init__(self):
        super().__init__("s2l_viz")
        self.p = PARAMS.declare(self)
        import foxglove

        self._fg = foxglove
        self.decimator = GaugeDecimator(self.p.gauge_rate_hz)
        self.image_throttle = Throttle(self.p.image_rate_hz)
        self.channels: dict = {}
        self.gauge_channels: dict = {}
        self.counts: dict = {}
        self._gauges_known = False   # until a block showed which channels the stream has
        for topic in [*TOPICS.values(), DIAGNOSTICS]:
            if topic.name == IMAGE and self.p.image_rate_hz <= 0:
                continue
            self.channels[topic.name] = self._ros_channel(topic.name, topic.type)
            qos = LATCHED_QOS if topic.qos == "latched" else STREAM_QOS
            # subscribed in the node's namespace (relative names: a second rig's viewer sees its
            # rig); served to Foxglove under the table's names, which the shipped layout uses
            self.create_subscription(message_class(topic.type), topic.relative,
                                     lambda data, name=topic.name: self.on_raw(name, data), qos, raw=True)
        self.decision_channel = foxglove.Channel(DECISION_TOPIC, schema=foxglove.Schema(
            name="s2l.viz.Decision", encoding="jsonschema", data=_json(DECISION_SCHEMA)), message_encoding="json")
        self.markers_channel = self._ros_channel(MARKER_POINTS_TOPIC, IMAGE_MARKER)
        for name in channel_names(self.p.gauge_channels):
            topic = channel_topic("bending", name)
            self.gauge_channels[topic] = self._ros_channel(topic, "std_msgs/msg/Float64")
        # after the fixed channels exist: a client connecting meanwhile could otherwise be told of a
        # channel the server does not know yet for it ("subscribe to unknown channel")
        try:
            self.server = foxglove.start_server(name="shake2learn", host=self.p.host, port=self.p.port)
        except Exception as exc:
            raise StartupError(f"cannot serve Foxglove on {self.p.host}:{self.p.port} ({exc}); another s2l_viz or "
                               "foxglove_bridge may hold the port: choose another with -p port:=N "
                               "(s2l-graph ... viz_port:=N)") from None
        self.get_logger().info(
            f"Foxglove WebSocket server on ws://{self.p.host}:{self.server.port} (Foxglove: Open connection -> "
            f"Foxglove WebSocket; layout docs/foxglove/s2l_layout.json); gauges at {self.p.gauge_rate_hz:g} Hz "
            f"per channel, images at {self.p.image_rate_hz:g} Hz")

    def _ros_channel(self, topic: str, msgtype: str):
        name, encoding, data = ros_schema(msgtype)
        return self._fg.Channel(topic, schema=self._fg.Schema(name=name, encoding=encoding, data=data),
                                message_encoding="cdr")

    # --- callbacks: hand over, never wait -----------------------------------------------------
    def on_raw(self, topic: str, data: bytes) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if topic == IMAGE and not self.image_throttle.allow(time.monotonic()):
            return
        channel = self.channels[topic]
        if channel.has_sinks():
            channel.log(data, log_time=self._now_ns())
        if topic == BENDING:
            self._gauges(data)
        elif topic == MARKERS and self.markers_channel.has_sinks():
            m = deserialize_message(data, MarkerFrame)
            self.markers_channel.log(marker_points(m.header.stamp, m.header.frame_id, m.xy, m.visible),
                                     log_time=self._now_ns())
        elif topic == ESTIMATE:
            self.decision_channel.log(decision_json(deserialize_message(data, ComEstimate)), log_time=self._now_ns())

    def _now_ns(self) -> int:
        """The node clock (sim time under use_sim_time, like the samples' stamps); wall time
        before the first /clock."""
        return self.get_clock().now().nanoseconds or time.time_ns()

    def _gauges(self, data: bytes) -> None:
        if self._gauges_known and not any(c.has_sinks() for c in self.gauge_channels.values()):
            return
        m = deserialize_message(data, SensorBlock)
        try:
            messages = block_samples(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
                                     m.first_sample_index, list(m.channel_names), m.sample_rate_hz, m.data,
                                     self.decimator)
        except ValueError as exc:   # a malformed block or a channel name that is no topic name
            self.get_logger().warning(f"gauge series skipped: {exc}", throttle_duration_sec=10.0)
            return
        for topic, t_ns, cdr in messages:
            channel = self.gauge_channels.get(topic)
            if channel is None:   # a channel not in gauge_channels: advertised when it first appears
                channel = self.gauge_channels[topic] = self._ros_channel(topic, "std_msgs/msg/Float64")
            channel.log(cdr, log_time=t_ns)
        self._gauges_known = True

    def close(self) -> None:
        self.server.stop()


def _json(schema: dict) -> bytes:
    import json

    return json.dumps(schema).encode()


def main(args=None):
    return run_node(VizNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

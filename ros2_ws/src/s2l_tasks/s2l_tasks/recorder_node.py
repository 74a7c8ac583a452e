"""recorder: every topic of the graph's namespace and /diagnostics, as raw CDR, into rosbag2-layout
MCAP bags.

    ros2 run s2l_tasks recorder --ros-args -p output_dir:=bags          # bags/s2l_YYYYmmdd_HHMMSS
    ros2 run s2l_tasks recorder --ros-args -p bag_path:=/tmp/run1 -p max_bag_duration_s:=60.0

Subscribes (raw=True: nothing is deserialised) to every topic of s2l_common.topics.TOPICS in its
own namespace (/s2l/... by default; names as they resolve, so a recorder in /rig2 records
/rig2/bending/raw, like rosbag2) and /diagnostics, with the table's QoS (latched topics transient
local, so events published before the recorder matched are still recorded; a subscription a
publisher's QoS cannot match is relaxed to it at the next graph poll). The table holds the
actions' hidden topics too (`regrasp/_action/feedback`, `regrasp/_action/status`, the same for
collect_trials; what `ros2 bag record --include-hidden-topics` adds), with their definitions
embedded, and task/goals, where the sequencer records each goal and its result. Plus `topics`,
plus any topic of the namespace that appears later (the graph is polled every `graph_poll_s`).
/clock is not recorded unless listed in `topics` (the player regenerates it from the log times).
Log time = receive time on the node clock (sim time under use_sim_time). The bag files are written
by a background thread (s2l_tasks.recording, on the bag layer s2l_common.bags), so a callback
never waits for the disk; chunks are closed every `flush_period_s`, so a SIGKILL loses well under
1 s (`s2l-bag recover PATH` makes the killed bag valid).

Services (std_srvs/srv/Trigger): recorder/start, recorder/stop, recorder/split (relative: in the
default namespace /s2l/recorder/start, ...). The bag's path is logged at start, returned by
start, and published on /diagnostics (status "recorder: recording", key "path"; the keys "clock"
(running, or waiting for /clock under use_sim_time) and "without_publisher" (the subscribed topics
no publisher has matched yet) tell when the recording is complete from here on:
`LiveSession.wait_until_recorded`).
"""
from __future__ import annotations

import fnmatch
import os
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from s2l_common.bags.metadata import TopicInfo
from s2l_common.bags.qos import offered_from_profile
from s2l_common.diagnostics import diagnostic_array, diagnostic_status, status_name
from s2l_common.node_main import StartupError, run_node
from s2l_common.params import Param, ParamSchema
from s2l_common.topics import CLOCK, DIAGNOSTICS, TOPICS, qos_profile

from .playback import message_class
from .recording import BackgroundWriter, Recording, RecordingError

#: History depth of every recording subscription, at least: a burst the callbacks have not taken
#: yet is never dropped by a shallow keep-last history (the action status topic offers depth 1).
RECORD_DEPTH = 200

SERVICE_START = "recorder/start"
SERVICE_STOP = "recorder/stop"
SERVICE_SPLIT = "recorder/split"

PARAMS = ParamSchema(
    Param("output_dir", "bags", "folder under which each recording gets a new folder named by its "
          "start time (s2l_YYYYmmdd_HHMMSS)", read_only=True),
    Param("bag_path", "", "exact bag folder for the (single) recording; must not exist; overrides "
          "output_dir", read_only=True),
    Param("autostart", True, "start recording at start-up (else wait for recorder/start)",
          read_only=True),
    Param("max_bag_size_mb", 0.0, "split into the next .mcap file at this size [MB]; 0 = never",
          min=0.0, max=1e6, read_only=True),
    Param("max_bag_duration_s", 0.0, "split into the next .mcap file after this much log time [s]; "
          "0 = never", min=0.0, max=1e7, read_only=True),
    Param("topics", [], "extra topics to record besides the namespace's and /diagnostics, e.g. "
          "['/clock'] (types from the graph); [] = none", read_only=True),
    Param("exclude", [], "topics not to record, as fnmatch patterns on the full or the "
          "namespace-relative name, e.g. ['camera/image_raw'] or ['/s2l/camera/*']; [] = none",
          read_only=True),
    Param("flush_period_s", 0.25, "close the open chunk at least this often [s] (data lost on a "
          "SIGKILL is about this much)", min=0.01, max=0.5, read_only=True),
    Param("graph_poll_s", 1.0, "how often to look for new topics in the namespace [s]", min=0.1, max=10.0,
          read_only=True),
)


class Recorder(Node):
    def __init__(self):
        super().__init__("recorder")
        self.p = PARAMS.declare(self)
        self._before_clock: list = []   # (topic, data) received before the first /clock
        self.extra_topics = [t for t in self.p.topics if t]
        self.exclude = [t for t in self.p.exclude if t]
        self.writer: BackgroundWriter | None = None
        self.recording_started = False
        self.subscriptions_by_topic: dict = {}
        self.topic_infos: dict[str, TopicInfo] = {}
        self.qos_by_topic: dict[str, QoSProfile] = {}
        self.received: dict[str, int] = {}
        self.skipped: set[str] = set()
        self.namespace_prefix = self.get_namespace().rstrip("/") + "/"
        self.clock_topic = self.resolve_topic_name(CLOCK.name)   # /clock, or where it is remapped
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.name))
        if self.p.autostart:  # before subscribing, so that nothing received is missed
            try:
                self.start()
            except (OSError, RecordingError) as exc:
                raise StartupError(str(exc)) from None
        for topic in [*TOPICS.values(), DIAGNOSTICS]:
            name = self.resolve_topic_name(topic.relative)
            if not self._excluded(name):
                self._subscribe(name, topic.type, qos_profile(topic.name))
        self.create_service(Trigger, SERVICE_START, self.on_start)
        self.create_service(Trigger, SERVICE_STOP, self.on_stop)
        self.create_service(Trigger, SERVICE_SPLIT, self.on_split)
        self.create_timer(self.p.graph_poll_s, self.poll_graph)
        # on the steady clock: under use_sim_time the diagnostics also say "waiting for /clock"
        self.create_timer(1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.poll_graph()

    # -- topics ---------------------------------------------------------------------------------

    def _excluded(self, name: str) -> bool:
        relative = name[len(self.namespace_prefix):] if name.startswith(self.namespace_prefix) else name
        return any(fnmatch.fnmatchcase(name, pattern) or fnmatch.fnmatchcase(relative, pattern)
                   for pattern in self.exclude)

    def _subscribe(self, name: str, type_name: str, offered: QoSProfile) -> None:
        """Record one topic; `offered`: its publishers' QoS (what the bag stores for playback)."""
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(offered.depth, RECORD_DEPTH),
                         reliability=offered.reliability, durability=offered.durability)
        try:
            info = TopicInfo(name, type_name, [offered_from_profile(offered)])
            msg_class = message_class(type_name)
        except (KeyError, ImportError, AttributeError, ValueError) as exc:
            if name not in self.skipped:
                self.skipped.add(name)
                self.get_logger().warning(f"not recording {name} ({type_name}): {exc}")
            return
        self.topic_infos[name] = info
        self.qos_by_topic[name] = qos
        self.received.setdefault(name, 0)
        if self.writer is not None:
            self.writer.add_topic(info)
        self._create_subscription(name, msg_class, qos)

    def _create_subscription(self, name: str, msg_class, qos: QoSProfile) -> None:
        now_ns = self.get_clock().now

        def on_message(data: bytes, topic: str = name) -> None:
            self.received[topic] += 1
            writer = self.writer
            if writer is None:
                return
            t_ns = now_ns().nanoseconds
            if t_ns == 0:
                # use_sim_time before the first /clock: the clock reads 0. Hold the message and
                # log it at the first real time, or the bag would start at t = 0 and a player
                # would wait decades for the next message.
                self._before_clock.append((topic, data))
                return
            while self._before_clock:
                held_topic, held = self._before_clock.pop(0)
                writer.put(held_topic, t_ns, held)
            writer.put(topic, t_ns, data)

        self.subscriptions_by_topic[name] = self.create_subscription(msg_class, name, on_message, qos, raw=True)

    def _adaptive_qos(self, name: str) -> QoSProfile:
        """Reliable / transient local only when every publisher offers it (else we would not match)."""
        pubs = self.get_publishers_info_by_topic(name)
        reliable = bool(pubs) and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
        latched = bool(pubs) and all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50 if latched else 200,
                          reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)

    def poll_graph(self) -> None:
        """Subscribe to the namespace's topics (and listed extras) that appeared since the last
        poll; relax a subscription that a publisher's QoS cannot match."""
        self._subscribe_new_topics()
        self._relax_to_publishers()

    def _relax_to_publishers(self) -> None:
        """A subscription stricter than one of its publishers (transient local to a volatile
        writer, reliable to a best-effort one) never matches it, and DDS says nothing. Such a
        subscription is replaced once by one that takes the publishers as they are, as rosbag2
        adapts its QoS to the offered one: e.g. an action server with rcl_action's volatile feedback
        (the table's is transient local), or a bag recorded with it and played back. The bag keeps
        the table's offered QoS for the topic."""
        for name, qos in list(self.qos_by_topic.items()):
            pubs = self.get_publishers_info_by_topic(name) if name in self.subscriptions_by_topic else []
            volatile = any(p.qos_profile.durability == DurabilityPolicy.VOLATILE for p in pubs)
            best_effort = any(p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in pubs)
            durability = DurabilityPolicy.VOLATILE if volatile else qos.durability
            reliability = ReliabilityPolicy.BEST_EFFORT if best_effort else qos.reliability
            if (durability, reliability) == (qos.durability, qos.reliability):
                continue
            relaxed = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos.depth, reliability=reliability,
                                 durability=durability)
            self.get_logger().info(f"{name}: a publisher offers {reliability.name.lower()}, "
                                   f"{durability.name.lower()}; recording it so")
            self.destroy_subscription(self.subscriptions_by_topic.pop(name))
            self.qos_by_topic[name] = relaxed
            self._create_subscription(name, message_class(self.topic_infos[name].type), relaxed)

    def _subscribe_new_topics(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self.subscriptions_by_topic or name in self.skipped:
                continue
            wanted = name in self.extra_topics or (
                name.startswith(self.namespace_prefix) and name not in (CLOCK.name, self.clock_topic))
            if not wanted or self._excluded(name):
                continue
            if len(types) != 1:
                self.skipped.add(name)
                self.get_logger().warning(f"not recording {name}: published with several types {types}")
                continue
            self.get_logger().info(f"recording new topic {name} ({types[0]})")
            self._subscribe(name, types[0], self._adaptive_qos(name))

    # -- recordings -----------------------------------------------------------------------------

    def _new_folder(self) -> Path:
        if self.p.bag_path:
            return Path(self.p.bag_path)
        base = Path(self.p.output_dir) / time.strftime("s2l_%Y%m%d_%H%M%S")
        folder, n = base, 1
        while folder.exists():
            folder, n = Path(f"{base}_{n}"), n + 1
        return folder

    def start(self) -> Path:
        if self.writer is not None:
            raise RecordingError(f"already recording to {self.writer.folder}")
        if self.p.bag_path and self.recording_started:
            raise RecordingError(f"bag_path {self.p.bag_path} was already recorded; set output_dir "
                                 "for one folder per recording")
        recording = Recording(self._new_folder(), max_bytes=int(self.p.max_bag_size_mb * 1e6),
                              max_duration_ns=int(self.p.max_bag_duration_s * 1e9))
        for info in self.topic_infos.values():
            recording.add_topic(info)
        self.writer = BackgroundWriter(recording, self.p.flush_period_s,
                                       on_error=lambda text: self.get_logger().error(text))
        self.recording_started = True
        self._resubscribe_latched()
        self.get_logger().info(f"recording to {os.path.abspath(recording.folder)}")
        return recording.folder

    def _resubscribe_latched(self) -> None:
        """A fresh transient-local subscription gets the publishers' latched history again, so a
        bag started later (or after a stop) still holds the current task state and events."""
        for name, qos in self.qos_by_topic.items():
            if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL and name in self.subscriptions_by_topic:
                old = self.subscriptions_by_topic.pop(name)
                self.destroy_subscription(old)
                self._create_subscription(name, message_class(self.topic_infos[name].type), qos)

    def stop(self) -> Path:
        writer, self.writer = self.writer, None
        if writer is None:
            raise RecordingError("not recording")
        files = writer.close()
        total = sum(f.message_count for f in files)
        text = (f"recorded {total} messages in {len(files)} file(s) to {os.path.abspath(writer.folder)}"
                + (f"; {writer.dropped} dropped after: {writer.error}" if writer.error else ""))
        if self.context.ok():
            self.get_logger().info(text)
        else:  # stopping on Ctrl-C: the context (and /rosout) is already shut down
            print(f"[recorder] {text}", file=sys.stderr, flush=True)
        return writer.folder

    def _trigger(self, action, response, verb: str):
        try:
            folder = action()
            response.success, response.message = True, f"{verb} {os.path.abspath(folder)}" if folder else verb
        except (OSError, RecordingError) as exc:
            response.success, response.message = False, str(exc)
        return response

    def on_start(self, _request, response):
        return self._trigger(self.start, response, "recording to")

    def on_stop(self, _request, response):
        return self._trigger(self.stop, response, "stopped; bag at")

    def on_split(self, _request, response):
        def split():
            if self.writer is None:
                raise RecordingError("not recording")
            self.writer.request_split()
            return self.writer.folder
        return self._trigger(split, response, "splitting")

    # -- health ---------------------------------------------------------------------------------

    def publish_diagnostics(self) -> None:
        w = self.writer
        if w is None:
            level, message, path = "ok", "not recording", ""
        elif w.error:
            level, message, path = "error", w.error, os.path.abspath(w.folder)
        else:
            level, message, path = "ok", f"recording to {os.path.abspath(w.folder)}", os.path.abspath(w.folder)
        values = {"path": path, "topics": len(self.subscriptions_by_topic),
                  "received": sum(self.received.values()),
                  # what a test or a user waits for before the first trial: a stream the
                  # recorder has not matched yet, or a clock that does not run, is missing from
                  # the bag (a held message gets the first clock's time)
                  "clock": "running" if self.get_clock().now().nanoseconds else "waiting for /clock",
                  "without_publisher": " ".join(name for name, sub in sorted(self.subscriptions_by_topic.items())
                                                if sub.get_publisher_count() == 0),
                  "node": self.get_fully_qualified_name()}
        if w is not None:
            values.update(written=w.written, queued=w.queued, dropped=w.dropped,
                          file=w.recording.current.path.name if w.recording.current else "")
        self.diag_pub.publish(diagnostic_array(self, diagnostic_status(
            status_name(self, "recording"), path or self.get_fully_qualified_name(), level, message, values)))

    def close(self) -> None:
        if self.writer is not None:
            self.stop()


def main(args=None):
    return run_node(Recorder, args)


if __name__ == "__main__":
    raise SystemExit(main())

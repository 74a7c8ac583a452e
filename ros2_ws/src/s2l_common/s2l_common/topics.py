"""The /s2l topic contract: names, types, QoS and nominal rates, in one place.

Every node, the recorder, the bag tools and the README table use this table, so a topic is
renamed or retyped here and nowhere else. Names are relative to the `/s2l` namespace and stay
remappable (`--ros-args -r bending/raw:=...`). Importing this module does not import rclpy;
`qos_profile()` does, lazily.
"""
from __future__ import annotations

from dataclasses import dataclass

NAMESPACE = "/s2l"


@dataclass(frozen=True)
class Topic:
    """One row of the topic table."""

    name: str          # absolute default name, e.g. "/s2l/bending/raw"
    type: str          # ROS type name, e.g. "s2l_msgs/msg/SensorBlock"
    qos: str           # "stream" | "sensor" | "latched" | "command"  (see qos_profile)
    rate: str          # nominal rate, for humans
    description: str


TOPICS: dict[str, Topic] = {t.name: t for t in [
    Topic("/s2l/bending/raw", "s2l_msgs/msg/SensorBlock", "stream", "50 Hz (20-sample blocks, 12 ch at 1 kHz)",
          "bending gauge voltages from daq_driver or rig_sim"),
    Topic("/s2l/camera/image_raw", "sensor_msgs/msg/Image", "sensor", "30 Hz",
          "camera frames (rig camera or rig_sim rendering)"),
    Topic("/s2l/camera/markers", "s2l_msgs/msg/MarkerFrame", "stream", "30 Hz",
          "tracked marker pixel positions from camera_tracker"),
    Topic("/s2l/servo/command", "trajectory_msgs/msg/JointTrajectory", "command", "on demand",
          "servo trajectories (joints shake, bend_left, bend_right, gripper; rad)"),
    Topic("/s2l/servo/state", "sensor_msgs/msg/JointState", "stream", ">= 50 Hz",
          "commanded (position) and read-back servo positions"),
    Topic("/s2l/trial/events", "s2l_msgs/msg/TrialEvent", "latched", "per event",
          "SHAKE_START / SHAKE_END / WINDOW_END / ABORTED with labels"),
    Topic("/s2l/com/estimate", "s2l_msgs/msg/ComEstimate", "latched", "one per trial",
          "decoded centre of mass from inference_node"),
    Topic("/s2l/task/state", "s2l_msgs/msg/TaskState", "latched", "per transition, 1 Hz while idle",
          "sequencer state machine"),
    Topic("/s2l/sim/truth", "s2l_msgs/msg/SimTruth", "stream", "10 Hz (simulation only)",
          "ground truth from rig_sim"),
]}

# Not in /s2l, but recorded and used by every driver.
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "stream", "1 Hz",
                    "driver health: rates, drops, saturation, serial errors")
CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", "sensor", "sim rate",
              "simulation / replay time for use_sim_time")

#: The policies behind each QoS kind, ROS-free (reliability, durability, depth; history keep last):
#: what qos_profile() builds and what a bag records as a topic's offered QoS.
QOS_POLICIES = {
    "stream": ("reliable", "volatile", 200),
    "sensor": ("best_effort", "volatile", 5),
    "latched": ("reliable", "transient_local", 50),
    "command": ("reliable", "volatile", 10),
}
#: The same in words (the README's QoS line).
QOS_DESCRIPTIONS = {kind: f"{r.replace('_', ' ')}, {d.replace('_', ' ')}, keep last {depth}"
                    for kind, (r, d, depth) in QOS_POLICIES.items()}


def qos_policies(kind_or_topic: str) -> tuple[str, str, int]:
    """(reliability, durability, depth) of a QoS kind or of a topic of the table.

    A kind is "stream", "sensor", "latched" or "command"; a topic is one of TOPICS, /diagnostics or
    /clock. ValueError for anything else.
    """
    topic = TOPICS.get(kind_or_topic) or {DIAGNOSTICS.name: DIAGNOSTICS, CLOCK.name: CLOCK}.get(kind_or_topic)
    kind = topic.qos if topic else kind_or_topic
    if kind not in QOS_POLICIES:
        raise ValueError(f"unknown QoS kind or topic {kind_or_topic!r}; kinds: {sorted(QOS_POLICIES)}, "
                         f"topics: {sorted(TOPICS)}")
    return QOS_POLICIES[kind]


def qos_profile(kind_or_topic: str):
    """The rclpy QoSProfile for a QoS kind ("stream", ...) or a topic name from TOPICS."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliability, durability, depth = qos_policies(kind_or_topic)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliability == "reliable"
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durability == "transient_local"
                      else DurabilityPolicy.VOLATILE)

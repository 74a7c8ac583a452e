"""The s2l graph's name contract: topics, services and actions in one place.

Topics with their names, types, QoS, rates and frames, and the services and actions.

Every node, the recorder, the bag tools and the README tables use these tables, so a name is
renamed or retyped here and nowhere else. The names are given in full, as they are in the default
namespace `/s2l` (and in the bags recorded there); nodes use their relative form ("bending/raw",
`Topic.relative`), which ROS resolves in the node's namespace, so `-r __ns:=/rig2` moves a node
and `-r bending/raw:=/foo` remaps one name. `/diagnostics` and `/clock` are global names and stay
absolute. Importing this module does not import rclpy; `qos_profile()` does, lazily.
"""
from __future__ import annotations

from dataclasses import dataclass

#: The namespace the graphs run in by default (s2l-graph, the launch files, and s2l_common.node_main
#: for a node started without `-r __ns:=...`).
NAMESPACE = "/s2l"


def relative_name(name: str) -> str:
    """The name a node passes to rclpy for a full default name.

    Args:
        name: e.g. ``"/s2l/bending/raw"``, or a global name such as ``"/diagnostics"``.

    Returns:
        ``"bending/raw"`` for a name in NAMESPACE; any other name unchanged.
    """
    prefix = NAMESPACE + "/"
    return name[len(prefix):] if name.startswith(prefix) else name


@dataclass(frozen=True)
class Topic:
    """One row of the topic table."""

    name: str          # full default name, e.g. "/s2l/bending/raw"
    type: str          # ROS type name, e.g. "s2l_msgs/msg/SensorBlock"
    qos: str           # a QoS kind of QOS_POLICIES ("stream", "sensor", ...)
    rate: str          # nominal rate, for humans
    description: str
    frame_id: str = ""  # header.frame_id of its messages (a frame of FRAMES); "" = not spatial

    @property
    def relative(self) -> str:
        """The name nodes use: relative to their namespace ("bending/raw"), or global."""
        return relative_name(self.name)


@dataclass(frozen=True)
class Action:
    """One action of the graph (rcl_action adds its feedback and status topics)."""

    name: str          # full default name, e.g. "/s2l/regrasp"
    type: str          # e.g. "s2l_msgs/action/Regrasp"
    server: str        # the node serving it
    description: str

    @property
    def relative(self) -> str:
        """The name nodes use: relative to their namespace."""
        return relative_name(self.name)

    @property
    def feedback(self) -> Topic:
        """The action's feedback topic (rcl_action's `<name>/_action/feedback`)."""
        return Topic(f"{self.name}/_action/feedback", f"{self.type}_FeedbackMessage", "action_feedback",
                     "per state change of a goal", f"{self.relative} feedback: the goal's id and feedback")

    @property
    def status(self) -> Topic:
        """The action's goal status topic (rcl_action's `<name>/_action/status`)."""
        return Topic(f"{self.name}/_action/status", "action_msgs/msg/GoalStatusArray", "action_status",
                     "per goal status change", f"{self.relative} goal statuses (accepted, executing, "
                     "succeeded, ...)")


@dataclass(frozen=True)
class Service:
    """One service of the graph."""

    name: str          # full default name, e.g. "/s2l/sequencer/abort"
    type: str          # e.g. "std_srvs/srv/Trigger"
    server: str
    description: str

    @property
    def relative(self) -> str:
        """The name nodes use: relative to their namespace."""
        return relative_name(self.name)


#: The frames named by the topics' header.frame_id (there is no TF tree; these say what the
#: coordinates of each message refer to).
FRAMES = {
    "world": "the rig's fixed frame: origin at the arm's mount point, z up, x along the bar's long "
             "axis at rest",
    "arm_base": "the soft arm's base, where it is mounted on the rig (fixed, at the world origin); "
                "the bending gauges sit on the arm's modules, each named by its channel",
    "camera_optical": "the camera's optical frame (image convention: x right, y down, z forward)",
}

ACTIONS: dict[str, Action] = {a.name: a for a in [
    Action("/s2l/regrasp", "s2l_msgs/action/Regrasp", "sequencer_node",
           "grasp, lift, shake, infer the COM, regrasp toward it (Task III)"),
    Action("/s2l/collect_trials", "s2l_msgs/action/CollectTrials", "sequencer_node",
           "labelled trials for readout training"),
]}

SERVICES: dict[str, Service] = {s.name: s for s in [
    Service("/s2l/sequencer/abort", "std_srvs/srv/Trigger", "sequencer_node",
            "ABORT to a safe hold"),
    Service("/s2l/inference/load_readout", "s2l_msgs/srv/LoadReadout", "inference_node",
            "load or reload a readout model file"),
    Service("/s2l/recorder/start", "std_srvs/srv/Trigger", "recorder", "start a new recording"),
    Service("/s2l/recorder/stop", "std_srvs/srv/Trigger", "recorder", "close the recording"),
    Service("/s2l/recorder/split", "std_srvs/srv/Trigger", "recorder",
            "continue the recording in its next .mcap file"),
    Service("/s2l/rig_sim/fault/unplug_maestro", "std_srvs/srv/Trigger", "rig_sim",
            "fault injection: unplug the simulated Maestro for fault_unplug_s, then replug it"),
    Service("/s2l/rig_sim/fault/drop_samples", "std_srvs/srv/Trigger", "rig_sim",
            "fault injection: leave out the next fault_gap_samples gauge samples (an index gap)"),
    Service("/s2l/rig_sim/fault/nan_burst", "std_srvs/srv/Trigger", "rig_sim",
            "fault injection: fault_nan_samples NaN gauge samples on fault_nan_channels"),
]}

TOPICS: dict[str, Topic] = {t.name: t for t in [
    Topic("/s2l/bending/raw", "s2l_msgs/msg/SensorBlock", "stream", "50 Hz (20-sample blocks, 12 ch at 1 kHz)",
          "bending gauge voltages from daq_driver or rig_sim", "arm_base"),
    Topic("/s2l/camera/image_raw", "sensor_msgs/msg/Image", "sensor", "30 Hz",
          "camera frames (rig camera or rig_sim rendering)", "camera_optical"),
    Topic("/s2l/camera/markers", "s2l_msgs/msg/MarkerFrame", "stream", "30 Hz",
          "tracked marker pixel positions from camera_tracker, or from rig_sim (track_markers)", "camera_optical"),
    Topic("/s2l/servo/command", "trajectory_msgs/msg/JointTrajectory", "command", "on demand",
          "servo trajectories (joints shake, bend_left, bend_right, gripper; rad)"),
    Topic("/s2l/servo/state", "sensor_msgs/msg/JointState", "stream", ">= 50 Hz",
          "read-back servo positions (the board's ramped pulses; rad), while the board answers"),
    Topic("/s2l/servo/commanded", "sensor_msgs/msg/JointState", "stream", ">= 50 Hz",
          "commanded servo positions (the trajectory's current targets; rad)"),
    Topic("/s2l/trial/events", "s2l_msgs/msg/TrialEvent", "latched", "per event",
          "SHAKE_START / SHAKE_END / WINDOW_END / ABORTED with labels"),
    Topic("/s2l/com/estimate", "s2l_msgs/msg/ComEstimate", "latched", "one per trial",
          "decoded centre of mass from inference_node"),
    Topic("/s2l/task/state", "s2l_msgs/msg/TaskState", "latched", "per transition, 1 Hz while idle",
          "sequencer state machine"),
    Topic("/s2l/task/goals", "s2l_msgs/msg/GoalEvent", "latched", "per goal accepted, rejected or finished",
          "the sequencer's action goals and their results"),
    Topic("/s2l/sim/truth", "s2l_msgs/msg/SimTruth", "stream", "10 Hz (simulation only)",
          "ground truth from rig_sim", "world"),
    *(topic for action in ACTIONS.values() for topic in (action.feedback, action.status)),
]}

# Global names: recorded and used by every driver, but not in the namespace.
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "stream", "1 Hz",
                    "driver health: rates, drops, saturation, serial errors")
CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", "sensor", "sim rate",
              "simulation / replay time for use_sim_time")

#: The policies behind each QoS kind, ROS-free (reliability, durability, depth; history keep last):
#: what qos_profile() builds and what a bag records as a topic's offered QoS. The action status is
#: rcl_action's default. The feedback is transient local (rcl_action: volatile, keep last 10), so a
#: recorder whose subscription the server's writer matches late still gets a goal's first feedback
#: once it does: DDS matches the two sides separately, and a reader can see the writer before the
#: writer sees it. s2l's goal client subscribes the same way; a volatile client is served too.
QOS_POLICIES = {
    "stream": ("reliable", "volatile", 200),
    "sensor": ("best_effort", "volatile", 5),
    "latched": ("reliable", "transient_local", 50),
    "command": ("reliable", "volatile", 10),
    "action_feedback": ("reliable", "transient_local", 50),
    "action_status": ("reliable", "transient_local", 1),
}
#: The same in words (the README's QoS line).
QOS_DESCRIPTIONS = {kind: f"{r.replace('_', ' ')}, {d.replace('_', ' ')}, keep last {depth}"
                    for kind, (r, d, depth) in QOS_POLICIES.items()}

_BY_NAME: dict[str, Topic] = {**TOPICS, DIAGNOSTICS.name: DIAGNOSTICS, CLOCK.name: CLOCK}
_BY_RELATIVE: dict[str, Topic] = {t.relative: t for t in _BY_NAME.values()}


def topic(name: str) -> Topic:
    """A topic of the tables (TOPICS, /diagnostics, /clock) by its full or its relative name.

    Args:
        name: ``"/s2l/bending/raw"`` or ``"bending/raw"``.

    Returns:
        The Topic.

    Raises:
        KeyError: no such topic (the message lists the known names).
    """
    found = _BY_NAME.get(name) or _BY_RELATIVE.get(name)
    if found is None:
        raise KeyError(f"{name!r} is not a topic of s2l_common.topics; topics: {sorted(_BY_NAME)}")
    return found


def qos_policies(kind_or_topic: str) -> tuple[str, str, int]:
    """(reliability, durability, depth) of a QoS kind ("stream", ...) or of a table's topic.

    The topic by its full or relative name; ValueError for anything else.
    """
    known = _BY_NAME.get(kind_or_topic) or _BY_RELATIVE.get(kind_or_topic)
    kind = known.qos if known else kind_or_topic
    if kind not in QOS_POLICIES:
        raise ValueError(f"unknown QoS kind or topic {kind_or_topic!r}; kinds: {sorted(QOS_POLICIES)}, "
                         f"topics: {sorted(_BY_NAME)}")
    return QOS_POLICIES[kind]


def qos_profile(kind_or_topic: str):
    """The rclpy QoSProfile for a QoS kind ("stream", ...) or a table's topic (full or relative name)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliability, durability, depth = qos_policies(kind_or_topic)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliability == "reliable"
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durability == "transient_local"
                      else DurabilityPolicy.VOLATILE)

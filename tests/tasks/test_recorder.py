"""recorder as its own process (the real executable) recording this test's publishers over DDS;
the bags are read back with rosbags' AnyReader and with the mcap reader + mcap-ros2-support."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from bag_checks import bag_topics, read_mcap, read_rosbags
from ros_harness import node_diagnostics

pytestmark = pytest.mark.ros

CHANNELS = [f"gauge_{i}" for i in range(12)]


def sensor_block(k: int):
    import numpy as np

    from s2l_common.blocks import pack
    from s2l_msgs.msg import SensorBlock

    msg = SensorBlock(channel_names=CHANNELS, sample_rate_hz=1000.0, num_samples=20,
                      first_sample_index=20 * k, unit="V")
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1000 + k, 7
    msg.data = pack(np.arange(240, dtype=np.float32).reshape(20, 12) + k)
    return msg


def wait_matched(ros, *publishers, timeout=30.0):
    assert ros.spin_until(lambda: all(p.get_subscription_count() > 0 for p in publishers), timeout), \
        "the recorder's subscriptions did not match"


def wait_acked(*publishers):
    from rclpy.duration import Duration

    for p in publishers:
        assert p.wait_for_all_acked(Duration(seconds=10))


def test_records_raw_messages_readable_by_rosbags_and_mcap(ros, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from s2l_common.bags import typestore
    from s2l_msgs.msg import SensorBlock, TrialEvent

    bag = tmp_path / "bag"
    # A latched event published before the recorder exists must still be recorded.
    events = ros.publisher(TrialEvent, "/s2l/trial/events")
    events.publish(TrialEvent(trial_id="t-early", kind=TrialEvent.SHAKE_START, label="+3",
                              container="bar", payload_mass_g=60.0))
    blocks = ros.publisher(SensorBlock, "/s2l/bending/raw")
    states = ros.publisher(JointState, "/s2l/servo/state")
    diags = ros.publisher(DiagnosticArray, "/diagnostics")
    proc = ros.launch("s2l_tasks", "recorder", bag_path=str(bag), flush_period_s=0.1, graph_poll_s=0.2)
    extra = ros.publisher(String, "/s2l/extra/note", qos=10)  # not in the topic table: found by polling
    wait_matched(ros, events, blocks, states, diags, extra)

    for k in range(120):
        blocks.publish(sensor_block(k))
        if k % 2 == 0:
            states.publish(JointState(name=["shake"], position=[0.01 * k]))
    diags.publish(DiagnosticArray(status=[DiagnosticStatus(name="test", hardware_id="hw-1", message="hi")]))
    extra.publish(String(data="hello"))
    wait_acked(blocks, states, diags, extra)
    output = ros.stop(proc)
    assert proc.returncode == 0, output
    assert f"recording to {bag}" in output

    for got in (read_rosbags(bag), read_mcap(bag)):
        assert [m.first_sample_index for m in got["/s2l/bending/raw"]] == [20 * k for k in range(120)]
        last = got["/s2l/bending/raw"][-1]
        assert list(last.data[:3]) == [119.0, 120.0, 121.0] and list(last.channel_names) == CHANNELS
        assert (last.header.stamp.sec, last.header.stamp.nanosec) == (1119, 7)  # original stamp
        assert ([round(m.position[0], 6) for m in got["/s2l/servo/state"]]
                == [round(0.01 * k, 6) for k in range(0, 120, 2)])
        assert [m.trial_id for m in got["/s2l/trial/events"]] == ["t-early"]
        assert [m.data for m in got["/s2l/extra/note"]] == ["hello"]
        ours = [s for m in got["/diagnostics"] for s in m.status if s.hardware_id == "hw-1"]
        assert len(ours) == 1 and ours[0].message == "hi"
        # the recorder reports itself (and the bag's path) on /diagnostics
        assert any(s.name == "recorder: recording" for m in got["/diagnostics"] for s in m.status)

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["bag_0.mcap"]
    by_topic = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert by_topic["/s2l/bending/raw"]["message_count"] == 120
    assert by_topic["/s2l/bending/raw"]["topic_metadata"]["type_description_hash"] == \
        typestore().hash_rihs01("s2l_msgs/msg/SensorBlock")
    assert by_topic["/s2l/trial/events"]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert "/clock" not in by_topic  # not recorded by default
    assert meta["message_count"] == sum(t["message_count"] for t in meta["topics_with_message_count"])


def test_splits_by_duration_and_by_size(ros, tmp_path):
    from s2l_common.bags import read_messages
    from s2l_common.bags.definitions import type_definition
    from s2l_msgs.msg import SensorBlock

    blocks = ros.publisher(SensorBlock, "/s2l/bending/raw")
    by_time = ros.launch("s2l_tasks", "recorder", bag_path=str(tmp_path / "t"), max_bag_duration_s=0.5)
    by_size = ros.launch("s2l_tasks", "recorder", bag_path=str(tmp_path / "s"), max_bag_size_mb=0.02)
    assert ros.spin_until(lambda: blocks.get_subscription_count() >= 2, 30)
    n = 80
    for k in range(n):  # 1.6 s at 50 Hz
        blocks.publish(sensor_block(k))
        ros.spin_for(0.02)
    wait_acked(blocks)
    for proc in (by_time, by_size):
        out = ros.stop(proc)
        assert proc.returncode == 0, out

    for name, limit in (("t", "time"), ("s", "size")):
        folder = tmp_path / name
        meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        files = meta["relative_file_paths"]
        assert files == [f"{name}_{i}.mcap" for i in range(len(files))]
        assert sorted(p.name for p in folder.glob("*.mcap")) == sorted(files)
        assert len(files) >= 3, (limit, files)
        assert sum(f["message_count"] for f in meta["files"]) == meta["message_count"]
        counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
        assert counts["/s2l/bending/raw"] == n
        assert [m.first_sample_index for _, _, _, m in read_messages(folder, ["/s2l/bending/raw"])] == \
            [20 * k for k in range(n)]
        # the summary section repeats each schema, i.e. each type's full definition (comments too)
        schemas = sum(len(type_definition(t["topic_metadata"]["type"])[0])
                      for t in meta["topics_with_message_count"])
        for f in meta["files"]:
            if limit == "time":
                assert f["duration"]["nanoseconds"] < 500_000_000
            else:  # split after the message that crossed 20 kB (~1 kB blocks); then the file's
                # summary (schemas, channels, indexes: a few kB) is appended
                assert (folder / f["path"]).stat().st_size < 20_000 + 1_500 + 8_000 + schemas
        assert sum(len(v) for v in read_mcap(folder).values()) == meta["message_count"]


def call(ros, client, timeout=20.0):
    from std_srvs.srv import Trigger

    assert client.wait_for_service(timeout_sec=timeout), f"{client.srv_name} not available"
    future = client.call_async(Trigger.Request())
    assert ros.spin_until(future.done, timeout)
    return future.result()


def test_start_stop_split_services(ros, tmp_path):
    from std_srvs.srv import Trigger

    from s2l_msgs.msg import SensorBlock, TaskState

    out_dir = tmp_path / "bags"
    state = ros.publisher(TaskState, "/s2l/task/state")
    state.publish(TaskState(state="STANDBY"))
    blocks = ros.publisher(SensorBlock, "/s2l/bending/raw")
    proc = ros.launch("s2l_tasks", "recorder", output_dir=str(out_dir), autostart=False)
    start, stop, split = (ros.node.create_client(Trigger, f"/s2l/recorder/{s}") for s in ("start", "stop", "split"))
    wait_matched(ros, blocks, state)

    assert not call(ros, stop).success  # not recording yet
    blocks.publish(sensor_block(0))  # not recording: not in any bag
    wait_acked(blocks)

    folders = []
    for run in range(2):
        r = call(ros, start)
        assert r.success, r.message
        folder = Path(r.message.split("recording to ", 1)[1])
        assert folder.parent == out_dir and folder.is_dir()
        folders.append(folder)
        assert not call(ros, start).success  # already recording
        blocks.publish(sensor_block(1 + 10 * run))
        wait_acked(blocks)
        r = call(ros, split)
        assert r.success, r.message
        blocks.publish(sensor_block(2 + 10 * run))
        wait_acked(blocks)
        r = call(ros, stop)
        assert r.success and str(folder) in r.message
    out = ros.stop(proc)
    assert proc.returncode == 0, out

    assert folders[0] != folders[1]
    for run, folder in enumerate(folders):
        meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert len(meta["relative_file_paths"]) == 2  # split in the middle
        got = read_rosbags(folder)
        assert [m.first_sample_index for m in got["/s2l/bending/raw"]] == [20 * (1 + 10 * run), 20 * (2 + 10 * run)]
        # the latched task state is in each bag, though it was published before either started
        assert [m.state for m in got["/s2l/task/state"]] == ["STANDBY"]


def test_bad_parameters_refuse_to_start(ros, tmp_path):
    existing = tmp_path / "exists"
    existing.mkdir()
    proc = ros.launch("s2l_tasks", "recorder", bag_path=str(existing))
    proc.wait(timeout=30)
    out = proc.stdout.read()
    assert proc.returncode == 2 and "already exists" in out, out
    proc = ros.launch("s2l_tasks", "recorder", bag_path=str(tmp_path / "x"), flush_period_s=2.0)
    proc.wait(timeout=30)
    out = proc.stdout.read()
    assert proc.returncode == 2 and "flush_period_s" in out, out
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("feedback_qos", ["table", "rcl_action"])
def test_records_the_action_topics_with_their_definitions_and_rcl_hashes(ros, tmp_path, request, feedback_qos):
    """An action server's hidden feedback and status topics are recorded (what `ros2 bag record
    --include-hidden-topics` adds), with the action messages' definitions embedded, so rosbags and
    the mcap reader decode them from the bag alone, and with the type hashes rcl computes. The
    feedback as the sequencer offers it (the table's transient local) and as rcl_action's default
    (volatile), which the recorder's transient-local subscription cannot match until it relaxes it."""
    from action_msgs.msg import GoalStatus
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.action import ActionClient, ActionServer
    from rclpy.qos import QoSProfile

    from s2l_common.topics import qos_profile
    from s2l_msgs.action import Regrasp

    bag = tmp_path / "bag"
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    states = ["STANDBY", "GRASP", "SHAKE", "DONE"]

    def execute(goal_handle):
        for state in states:
            goal_handle.publish_feedback(Regrasp.Feedback(state=state, detail=f"in {state}"))
        goal_handle.succeed()
        return Regrasp.Result(success=True, label="+4", trial_id="t1")

    # destroyed at the end (request.addfinalizer below): an action server left on the harness's
    # node stays discoverable and would show up in the next module's recordings
    offered = qos_profile("action_feedback") if feedback_qos == "table" else QoSProfile(depth=10)
    server = ActionServer(ros.node, Regrasp, "/s2l/regrasp", execute_callback=execute,
                          feedback_pub_qos_profile=offered)
    feedback, status = "/s2l/regrasp/_action/feedback", "/s2l/regrasp/_action/status"
    # /diagnostics not recorded: the recorder's `received` count is then the action topics' alone
    proc = ros.launch("s2l_tasks", "recorder", bag_path=str(bag), flush_period_s=0.1, exclude=["/diagnostics"],
                      graph_poll_s=0.2)

    def matched():   # the recorder's own word: both topics have a publisher matched
        values = node_diagnostics(diags, "/s2l/recorder")
        return values is not None and not {feedback, status} & set(values["without_publisher"].split())
    assert ros.spin_until(matched, timeout=30), ros.stop(proc)
    client = ActionClient(ros.node, Regrasp, "/s2l/regrasp")
    request.addfinalizer(client.destroy)
    request.addfinalizer(server.destroy)
    assert client.wait_for_server(timeout_sec=30)
    sent = client.send_goal_async(Regrasp.Goal(container="bar"))
    assert ros.spin_until(sent.done, timeout=30) and sent.result().accepted
    result = sent.result().get_result_async()
    assert ros.spin_until(result.done, timeout=30) and result.result().status == GoalStatus.STATUS_SUCCEEDED
    goal_id = bytes(sent.result().goal_id.uuid)
    rcl_hashes = {t: str(ros.node.get_publishers_info_by_topic(t)[0].topic_type_hash) for t in (feedback, status)}
    # Every feedback message (reliable, depth 10) and the final status reach the recorder; the
    # status topic keeps 1 message (rcl_action's QoS), so the ACCEPTED one may be superseded before
    # delivery. Wait for two of the recorder's 1 Hz reports after the result: by then its
    # callbacks have taken what DDS delivered within a second.
    reports = lambda: [int(kv.value) for d in diags for s in d.status if s.name == "recorder: recording"  # noqa: E731
                       for kv in s.values if kv.key == "received"]
    seen = len(reports())
    assert ros.spin_until(lambda: len(reports()) >= seen + 2 and reports()[-1] >= len(states) + 1, timeout=20), \
        (reports(), ros.stop(proc))
    output = ros.stop(proc)
    assert proc.returncode == 0, output
    assert "not recording" not in output, output

    for got in (read_rosbags(bag), read_mcap(bag)):
        fb = got[feedback]
        assert [m.feedback.state for m in fb] == states and fb[0].feedback.detail == "in STANDBY"
        assert all(bytes(m.goal_id.uuid) == goal_id for m in fb)
        final = got[status][-1].status_list
        assert [(bytes(s.goal_info.goal_id.uuid), s.status) for s in final] == \
            [(goal_id, GoalStatus.STATUS_SUCCEEDED)]
    topics = bag_topics(bag)
    for topic, type_name in ((feedback, "s2l_msgs/action/Regrasp_FeedbackMessage"),
                             (status, "action_msgs/msg/GoalStatusArray")):
        meta = topics[topic]["topic_metadata"]
        assert meta["type"] == type_name
        assert meta["type_description_hash"] == rcl_hashes[topic]      # the hash rcl computes
    assert topics[status]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    if feedback_qos == "rcl_action":
        assert f"{feedback}: a publisher offers reliable, volatile; recording it so" in output, output


def test_diagnostics_say_what_is_not_recorded_yet(ros, tmp_path):
    """Under use_sim_time the recorder reports (on the steady clock, so it reports at all) that
    its clock waits for /clock, and lists each subscribed topic no publisher has matched; both
    clear once the clock runs and a publisher matches (what LiveSession.wait_until_recorded reads)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    from s2l_msgs.msg import SensorBlock

    diags = ros.collect(DiagnosticArray, "/diagnostics")
    proc = ros.launch("s2l_tasks", "recorder", bag_path=str(tmp_path / "bag"), use_sim_time=True)

    def latest():
        return node_diagnostics(diags, "/s2l/recorder")

    assert ros.spin_until(lambda: latest() is not None, timeout=30), ros.stop(proc)
    first = latest()
    assert first["clock"] == "waiting for /clock", first
    assert "/s2l/bending/raw" in first["without_publisher"].split(), first
    blocks = ros.publisher(SensorBlock, "/s2l/bending/raw")
    clock = ros.publisher(Clock, "/clock")
    wait_matched(ros, blocks, clock)

    def ready():
        clock.publish(Clock(clock=sensor_block(0).header.stamp))
        values = latest()
        return values["clock"] == "running" and "/s2l/bending/raw" not in values["without_publisher"].split()

    assert ros.spin_until(ready, timeout=30), (latest(), ros.stop(proc))
    assert "/s2l/servo/state" in latest()["without_publisher"].split()   # still nobody publishes it
    ros.stop(proc)
    assert proc.returncode == 0

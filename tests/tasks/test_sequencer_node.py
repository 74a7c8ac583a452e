"""sequencer_node as its own process: the Regrasp action over DDS, with the test playing the
inference node (it answers SHAKE_END with a ComEstimate), and the ABORT path."""
from __future__ import annotations

import math
import pathlib

import pytest
import yaml

pytestmark = pytest.mark.ros


def fast_primitives(tmp_path: pathlib.Path) -> str:
    """The package's primitives with every motion shortened, so the test takes seconds."""
    from s2l_tasks.primitives import default_primitives_path

    doc = yaml.safe_load(default_primitives_path().read_text())
    for name, wps in doc["primitives"].items():
        if name != "shake":
            for wp in wps:
                wp["t"] = min(wp["t"], 0.2)
    for wps in doc["reposition"].values():
        for wp in wps:
            wp["t"] = 0.2
    doc["settle_s"], doc["ringdown_s"] = 0.05, 0.5
    doc["timeouts"]["INFER"] = 2.0
    path = tmp_path / "primitives.yaml"
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def _send_goal(ros, client, goal, feedback, while_running=None):
    """The goal's result (and its handle); `while_running(handle)` is called once it is accepted."""
    assert client.wait_for_server(timeout_sec=30)
    fut = client.send_goal_async(goal, feedback_callback=lambda f: feedback.append(f.feedback))
    assert ros.spin_until(fut.done, timeout=60)
    handle = fut.result()
    assert handle.accepted
    if while_running is not None:
        while_running(handle)
    res = handle.get_result_async()
    assert ros.spin_until(res.done, timeout=60)
    return res.result(), handle


@pytest.mark.flaky(reruns=2)  # an action request can be lost while DDS discovery settles under load
def test_regrasp_goal_runs_to_done_with_the_estimate(ros, tmp_path):
    from rclpy.action import ActionClient
    from trajectory_msgs.msg import JointTrajectory

    from s2l_common.topics import qos_profile
    from s2l_msgs.action import Regrasp
    from s2l_msgs.msg import ComEstimate, GoalEvent, TaskState, TrialEvent

    events = ros.collect(TrialEvent, "/s2l/trial/events")
    goals = ros.collect(GoalEvent, "/s2l/task/goals")
    commands = ros.collect(JointTrajectory, "/s2l/servo/command")
    states = ros.collect(TaskState, "/s2l/task/state")
    estimates = ros.publisher(ComEstimate, "/s2l/com/estimate")

    def answer(ev):  # the test plays inference_node
        if ev.kind == TrialEvent.SHAKE_END:
            msg = ComEstimate(trial_id=ev.trial_id, status="ok", label="+4", offset=3.8, margin=0.9)
            msg.header.stamp = ev.header.stamp
            estimates.publish(msg)
    ros.node.create_subscription(TrialEvent, "/s2l/trial/events", answer, qos_profile("/s2l/trial/events"))
    ros.launch("s2l_tasks", "sequencer_node", primitives=fast_primitives(tmp_path))
    feedback = []
    result, handle = _send_goal(ros, ActionClient(ros.node, Regrasp, "/s2l/regrasp"), Regrasp.Goal(container="bar"),
                                feedback)
    assert result.status == 4, result.result.message          # GoalStatus.STATUS_SUCCEEDED
    r = result.result
    assert r.success and r.label == "+4" and math.isclose(r.offset, 3.8, abs_tol=1e-6)
    assert [f.state for f in feedback] == ["STANDBY", "APPROACH", "GRASP", "LIFT", "SHAKE", "RINGDOWN", "INFER",
                                           "RELEASE", "REPOSITION", "REGRASP", "LIFT", "DONE"]
    kinds = [e.kind for e in events]
    assert kinds == [TrialEvent.SHAKE_START, TrialEvent.SHAKE_END, TrialEvent.WINDOW_END]
    assert all(e.trial_id == r.trial_id and e.container == "bar" for e in events)
    shake = [c for c in commands if "shake" in c.joint_names and len(c.points) == 4]
    assert len(shake) == 1
    t_start = shake[0].header.stamp.sec + shake[0].header.stamp.nanosec * 1e-9
    t_end = events[1].header.stamp.sec + events[1].header.stamp.nanosec * 1e-9
    assert t_end - t_start == pytest.approx(0.20, abs=1e-6)
    assert ros.spin_until(lambda: states and states[-1].state == "DONE", timeout=5)
    # the goal and its result, recorded on task/goals with the action's goal id
    assert ros.spin_until(lambda: len(goals) >= 2, timeout=10)
    accepted, finished = goals
    assert [accepted.kind, finished.kind] == [GoalEvent.ACCEPTED, GoalEvent.FINISHED]
    assert accepted.action == finished.action == "/s2l/regrasp"
    assert bytes(accepted.goal_id.uuid) == bytes(finished.goal_id.uuid) == bytes(handle.goal_id.uuid)
    assert (accepted.status, finished.status) == (1, 4)      # STATUS_ACCEPTED, STATUS_SUCCEEDED
    assert yaml.safe_load(accepted.goal) == yaml.safe_load(finished.goal) == {"container": "bar"}
    assert accepted.result == ""
    done = yaml.safe_load(finished.result)
    assert done["success"] is True and done["label"] == "+4" and done["trial_id"] == r.trial_id
    assert done["offset"] == pytest.approx(3.8, abs=1e-6) and finished.detail == r.message


@pytest.mark.flaky(reruns=2)  # an action request can be lost while DDS discovery settles under load
def test_regrasp_without_estimate_aborts(ros, tmp_path):
    from rclpy.action import ActionClient

    from s2l_msgs.action import CollectTrials, Regrasp
    from s2l_msgs.msg import GoalEvent, TrialEvent

    events = ros.collect(TrialEvent, "/s2l/trial/events")
    goals = ros.collect(GoalEvent, "/s2l/task/goals")
    ros.launch("s2l_tasks", "sequencer_node", primitives=fast_primitives(tmp_path))
    second = []

    def send_another(_handle):   # the sequencer is busy: a second goal is refused, and recorded
        client = ActionClient(ros.node, CollectTrials, "/s2l/collect_trials")
        assert client.wait_for_server(timeout_sec=30)
        fut = client.send_goal_async(CollectTrials.Goal(count=2, container="bar", payload_mass_g=60.0, label="+3"))
        assert ros.spin_until(fut.done, timeout=30)
        second.append(fut.result())

    result, _ = _send_goal(ros, ActionClient(ros.node, Regrasp, "/s2l/regrasp"), Regrasp.Goal(container="bar"), [],
                           while_running=send_another)
    assert result.status == 6 and not result.result.success   # STATUS_ABORTED
    assert "timeout in INFER" in result.result.message
    assert ros.spin_until(lambda: any(e.kind == TrialEvent.ABORTED for e in events), timeout=5)
    assert not second[0].accepted
    assert ros.spin_until(lambda: len(goals) >= 3, timeout=10)
    by_kind = {g.kind: g for g in goals}
    rejected = by_kind[GoalEvent.REJECTED]
    assert rejected.action == "/s2l/collect_trials" and rejected.detail.startswith("busy in ")
    assert yaml.safe_load(rejected.goal) == {"count": 2, "container": "bar", "payload_mass_g": 60.0, "label": "+3"}
    assert bytes(rejected.goal_id.uuid) == bytes(16) and rejected.status == 0
    finished = by_kind[GoalEvent.FINISHED]
    assert finished.status == 6 and "timeout in INFER" in finished.detail
    assert yaml.safe_load(finished.result)["success"] is False


def test_bad_primitives_file_refuses_to_start(ros, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 2\n")
    proc = ros.launch("s2l_tasks", "sequencer_node", primitives=str(bad))
    proc.wait(timeout=30)
    out = proc.stdout.read()
    assert proc.returncode == 2 and "primitives" in out and "version: 1" in out


@pytest.mark.flaky(reruns=2)  # an action request can be lost while DDS discovery settles under load
def test_servo_bus_lost_aborts_the_trial_and_a_goal_waits_for_it(ros, tmp_path):
    """The test plays servo_driver's bus diagnostics: the bus lost during CollectTrials ABORTs the
    running trial with the reason; a goal sent while the bus is down waits for it (servo_wait_s)
    and runs once it is back; one whose bus never comes back is aborted saying so."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.action import ActionClient

    from s2l_msgs.action import CollectTrials
    from s2l_msgs.msg import TaskState, TrialEvent

    bus = {"connected": True, "connects": 1}
    diag = ros.publisher(DiagnosticArray, "/diagnostics")

    def report():
        values = {"connected": str(bus["connected"]), "connects": str(bus["connects"]), "node": "/s2l/servo_driver"}
        diag.publish(DiagnosticArray(status=[DiagnosticStatus(
            name="servo_driver: bus", message="connected" if bus["connected"] else "disconnected: unplugged",
            values=[KeyValue(key=k, value=v) for k, v in values.items()])]))
    ros.node.create_timer(0.1, report)
    events = ros.collect(TrialEvent, "/s2l/trial/events")
    states = ros.collect(TaskState, "/s2l/task/state")
    ros.launch("s2l_tasks", "sequencer_node", primitives=fast_primitives(tmp_path), servo_wait_s=2.0)
    client = ActionClient(ros.node, CollectTrials, "/s2l/collect_trials")
    goal = CollectTrials.Goal(count=3, container="bar", payload_mass_g=60.0, label="+3")

    def unplug_in_second_trial(_handle):
        assert ros.spin_until(lambda: len({s.trial_id for s in states if s.state == "APPROACH"}) >= 2
                              and states[-1].state == "GRASP", timeout=30)
        bus["connected"] = False
    ros.spin_for(1.0)   # the sequencer has the bus report
    result, _ = _send_goal(ros, client, goal, [], while_running=unplug_in_second_trial)
    assert result.status == 6 and "servo bus lost: disconnected: unplugged" in result.result.message
    assert result.result.collected == 1
    assert ros.spin_until(lambda: any(e.kind == TrialEvent.ABORTED for e in events), timeout=5)
    aborted = [e for e in events if e.kind == TrialEvent.ABORTED]
    assert len(aborted) == 1 and aborted[0].trial_id == states[-1].trial_id and "servo bus lost" in aborted[0].detail

    # sent while the bus is down: waits, then runs once servo_driver is connected again
    def replug(_handle):
        ros.spin_for(0.8)
        assert not any(s.state == "APPROACH" and s.trial_id not in {e.trial_id for e in events} for s in states[-3:])
        bus.update(connected=True, connects=2)
    result, _ = _send_goal(ros, client, CollectTrials.Goal(count=1, container="bar", payload_mass_g=60.0, label="+3"),
                           [], while_running=replug)
    assert result.status == 4 and result.result.collected == 1, result.result.message

    bus["connected"] = False       # and never back: aborted after servo_wait_s, saying why
    ros.spin_for(0.5)
    one = CollectTrials.Goal(count=1, container="bar", payload_mass_g=60.0, label="+3")
    result, _ = _send_goal(ros, client, one, [])
    assert result.status == 6 and result.result.collected == 0
    assert "servo bus not connected after 2 s: disconnected: unplugged" in result.result.message

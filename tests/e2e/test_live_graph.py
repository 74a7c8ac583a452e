"""The whole graph on the simulated rig, faster than real time, end to end:

- a readout trained (s2l-train) on generated trials at o = -3/+3 decodes a live trial at the
  unseen o = +4 (Task III's extrapolation) among all nine cells;
- the Regrasp goal runs STANDBY .. DONE and the regrasp lowers the tilt;
- the recording holds every topic of the graph, the actions' feedback and status and a record of
  each goal and result (read back with rosbags and with the mcap reader);
- labelled CollectTrials are recorded twice — one recorder is SIGKILLed — and the recovered bag
  (s2l-bag recover) re-trains to the same readout as the cleanly closed one;
- replaying the recording (player) into a fresh inference_node gives the live ComEstimate.
"""
from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

from bag_checks import read_mcap, read_rosbags
from ros_harness import executable_path, free_port
from s2l_tasks.graph import NodeSpec
from s2l_tasks.session import LiveSession

# the graph's DDS discovery on 2 loaded cores occasionally misses the 60 s wait for the action
# server: a rerun rebuilds the (module-scoped) live session once
pytestmark = [pytest.mark.ros, pytest.mark.flaky(reruns=1)]
RATE = 2.0   # sim time per wall time


def _cli(pkg, exe, *args, timeout=300):
    proc = subprocess.run([executable_path(pkg, exe), *args], capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{exe} {' '.join(args)}:\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def readout(tmp_path_factory):
    """The paper's Task III training set (60 g, o = -3/+3), generated and trained with the CLIs."""
    d = tmp_path_factory.mktemp("readout")
    _cli("s2l_tasks", "s2l-sim", "generate", "--arm", "bending", "--container", "bar", "--mass", "60",
         "--positions", "-3", "+3", "--trials", "14", "--seed", "2", "--out", str(d / "train"), "--no-progress")
    _cli("s2l_inference", "s2l-train", str(d / "train"), "--representation", "summary", "--model",
         str(d / "bar.npz"), "--report", str(d / "bar.json"), "--no-progress")
    return d


@pytest.fixture(scope="module")
def live(readout, tmp_path_factory):
    """One live session: Regrasp with the payload at the unseen +4, then 2 labelled CollectTrials
    (labelled +3 for the recording tests); two recorders, the second killed with SIGKILL."""
    out = tmp_path_factory.mktemp("live")
    overrides = {"container": "bar", "payload_mass_g": 60.0, "payload_position": "+4", "seed": 3,
                 "rate_factor": RATE, "render": "off", "camera": False, "readout": str(readout / "bar.npz"),
                 # +4 was never trained: its window is out of the training distribution by
                 # design (docs/readout.md, Confidence), so the node answers and flags it
                 "ood_action": "warn", "bag_dir": str(out / "bags"),
                 "maestro_port": str(out / "maestro"), "viz_port": free_port()}
    killed = NodeSpec(name="recorder_killed", package="s2l_tasks", executable="recorder",
                      parameters={"bag_path": str(out / "killed"), "use_sim_time": True})
    feedback = []
    with LiveSession("sim_graph", overrides, out / "logs", extra_nodes=[killed]) as session:
        # the bag holds the trials and the goals' whole story only if the recorder records
        # (matched publishers, a running clock) before the first goal
        session.wait_until_recorded()
        regrasp = session.regrasp("bar", timeout=120, on_feedback=feedback.append)
        collect = session.collect(2, "bar", 60.0, "+3", timeout=120)
        session.spin_for(1.5 / RATE + 1.0)        # > 1 s of data after the last trial
        session.kill("recorder_killed")
        session.stop_recorder()
    bags = sorted(p.parent for p in (out / "bags").glob("**/metadata.yaml"))
    return {"out": out, "regrasp": regrasp, "collect": collect, "estimates": session.estimates,
            "codes": session.exit_codes, "bag": bags[-1] if bags else None, "feedback": feedback}


def test_regrasp_reaches_done_with_the_right_estimate(live):
    """The unseen +4 (trained on -3/+3 only) is decoded beyond +2.5, the class that calls for the
    2-cell regrasp, and the regrasp moves toward it. The simulated rig decodes +4 beyond +2.5 in
    10/10 trials of every evaluation seed set (make paper, Task III) and live ybar was +3.63..+6.70
    in make demo-check's ten runs; which cell exactly (+3 or +4, the same move) is their
    measurement over many draws, not one live trial's."""
    r = live["regrasp"]
    assert r.success, r.message
    assert r.offset > 2.5, f"live trial decoded as {r.label} (offset {r.offset:+.2f})"
    est = next(e for e in live["estimates"] if e.trial_id == r.trial_id)
    assert est.status == "ok" and est.label == r.label and est.margin > 0
    # the calibrated readout's confidence and OOD score arrive over DDS with the estimate
    assert 0 <= est.confidence < 1 and est.prediction_level == pytest.approx(0.9)
    assert set(est.prediction_set) <= set(est.target_labels)
    assert math.isfinite(est.ood_score) and math.isfinite(est.ood_threshold) and est.ood_threshold > 0
    assert not est.provisional and est.window_s == pytest.approx(3.0)
    states = [f.state for f in live["feedback"]]
    assert states[0] == "STANDBY" and states[-1] == "DONE" and "REGRASP" in states
    assert r.tilt_after_deg < r.tilt_before_deg, (r.tilt_before_deg, r.tilt_after_deg)
    assert {n: c for n, c in live["codes"].items() if n != "recorder_killed"} == \
        {n: 0 for n in live["codes"] if n != "recorder_killed"}, live["codes"]


def test_the_recording_holds_every_topic(live):
    from rosbags.highlevel import AnyReader

    assert live["bag"] is not None
    with AnyReader([live["bag"]]) as reader:
        counts = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
    for topic in ["/s2l/bending/raw", "/s2l/servo/command", "/s2l/servo/state", "/s2l/servo/commanded",
                  "/s2l/trial/events", "/s2l/com/estimate", "/s2l/task/state", "/s2l/task/goals", "/s2l/sim/truth",
                  "/s2l/regrasp/_action/feedback", "/s2l/regrasp/_action/status",
                  "/s2l/collect_trials/_action/feedback", "/s2l/collect_trials/_action/status", "/diagnostics"]:
        assert counts.get(topic, 0) > 0, f"{topic} missing from the recording: {counts}"
    assert counts["/s2l/trial/events"] == 3 * 3            # regrasp + 2 collected trials
    assert counts["/s2l/com/estimate"] == 3


def test_the_recording_holds_each_goal_its_feedback_status_and_result(live):
    """Read back with rosbags and with the mcap reader: for each goal (Regrasp, then CollectTrials)
    its GoalEvents (accepted with the goal, finished with the result), its feedback and its final
    status, all under the one goal id."""
    import yaml

    from s2l_msgs.msg import GoalEvent

    regrasp, collect = live["regrasp"], live["collect"]
    for got in (read_rosbags(live["bag"]), read_mcap(live["bag"])):
        goals = got["/s2l/task/goals"]
        assert [(g.action, g.kind) for g in goals] == [
            ("/s2l/regrasp", GoalEvent.ACCEPTED), ("/s2l/regrasp", GoalEvent.FINISHED),
            ("/s2l/collect_trials", GoalEvent.ACCEPTED), ("/s2l/collect_trials", GoalEvent.FINISHED)]
        assert yaml.safe_load(goals[0].goal) == {"container": "bar"}
        done = yaml.safe_load(goals[1].result)
        assert (done["success"], done["label"], done["trial_id"]) == (True, regrasp.label, regrasp.trial_id)
        assert done["tilt_after_deg"] == pytest.approx(regrasp.tilt_after_deg, abs=1e-4)
        assert yaml.safe_load(goals[2].goal) == {"count": 2, "container": "bar", "payload_mass_g": 60.0, "label": "+3"}
        assert yaml.safe_load(goals[3].result)["trial_ids"] == list(collect.trial_ids)
        for action, accepted, finished in (("regrasp", goals[0], goals[1]), ("collect_trials", goals[2], goals[3])):
            goal_id = bytes(accepted.goal_id.uuid)
            assert bytes(finished.goal_id.uuid) == goal_id and finished.status == 4      # SUCCEEDED
            feedback = got[f"/s2l/{action}/_action/feedback"]
            assert feedback and all(bytes(f.goal_id.uuid) == goal_id for f in feedback)
            assert feedback[-1].feedback.state == "DONE"
            final = {bytes(s.goal_info.goal_id.uuid): s.status
                     for s in got[f"/s2l/{action}/_action/status"][-1].status_list}
            assert final[goal_id] == 4
        assert [f.feedback.state for f in got["/s2l/regrasp/_action/feedback"]] == [f.state for f in live["feedback"]]


def test_killed_recording_recovers_and_retrains_to_the_same_readout(live, readout, tmp_path):
    from s2l_inference.core import Readout

    _cli("s2l_tasks", "s2l-bag", "recover", str(live["out"] / "killed"))
    killed = live["out"] / "killed.recovered"     # the new bag beside the killed one
    assert len(live["collect"].trial_ids) == 2
    models = {}
    for name, bag in (("clean", live["bag"]), ("recovered", killed)):
        model = tmp_path / f"{name}.npz"
        # live +3 trials (labels from the CollectTrials events) + generated -3 trials
        _cli("s2l_inference", "s2l-train", str(bag), str(readout / "train"), "--select-labels", "-3", "+3",
             "--representation", "summary", "--protocol", "loo", "--model", str(model), "--no-progress")
        models[name] = Readout.load(model)
    np.testing.assert_allclose(models["recovered"].coef_, models["clean"].coef_, rtol=0, atol=1e-6)
    assert models["recovered"].train_trial_ids == models["clean"].train_trial_ids


@pytest.mark.flaky(reruns=2)  # timing over DDS on 2 shared cores; a miss is a drop, not a bug
def test_replay_into_inference_gives_the_live_estimate(live, readout, ros):
    from s2l_msgs.msg import ComEstimate

    got = ros.collect(ComEstimate, "/s2l/com/estimate")
    node = ros.launch("s2l_inference", "inference_node", readout=str(readout / "bar.npz"),
                      ood_action="warn", use_sim_time=True)   # as live: the unseen +4 is flagged, not rejected

    def inference_listens():   # this very node, not some other subscriber of the topics
        return all(any(i.node_name == "inference_node" for i in ros.node.get_subscriptions_info_by_topic(t))
                   for t in ("/s2l/bending/raw", "/s2l/trial/events"))
    assert ros.spin_until(inference_listens, timeout=60), ros.stop(node)
    # rate 2: faster replay under CI load can overflow the reliable keep-last history (a gap)
    player = ros.launch("s2l_tasks", "player", bag=str(live["bag"]), rate=2.0,
                        topics=["/s2l/bending/raw", "/s2l/trial/events"],
                        wait_for_subscribers=["/s2l/bending/raw", "/s2l/trial/events"])
    ok = ros.spin_until(lambda: len(got) >= 3, timeout=90)
    assert ok, (f"{len(got)} estimates from the replay\n--- player:\n{ros.stop(player)}"
                f"\n--- inference_node:\n{ros.stop(node)}")
    live_by_id = {e.trial_id: e for e in live["estimates"]}
    for est in got[:3]:
        ref = live_by_id[est.trial_id]
        assert (est.label, est.status) == (ref.label, ref.status)
        np.testing.assert_allclose(est.output, ref.output, rtol=0, atol=1e-5)
        assert est.header.stamp == ref.header.stamp


def test_two_simulated_rigs_share_one_domain_without_crosstalk(readout, tmp_path):
    """The whole sim graph twice in one DDS domain: in the default namespace /s2l and in /rig2
    (with its own /rig2/clock, Maestro and viewer port), payloads on opposite sides. Both Regrasp goals run at
    once; each rig decodes its own payload, and each recording holds only its own rig's topics,
    trials, truth and goals."""
    import concurrent.futures

    import yaml

    rigs = {"/s2l": {"payload_position": "+4", "seed": 5},
            "/rig2": {"payload_position": "-3", "seed": 6, "namespace": "/rig2", "clock_topic": "/rig2/clock"}}
    sessions = {}
    for ns, own in rigs.items():
        d = tmp_path / ns.strip("/")
        overrides = {"container": "bar", "payload_mass_g": 60.0, "rate_factor": 1.0, "render": "off",
                     "camera": False, "readout": str(readout / "bar.npz"), "bag_dir": str(d / "bags"),
                     "ood_action": "warn",   # +4 is out of the training distribution by design
                     "maestro_port": str(d / "maestro"), "viz_port": free_port(), **own}
        sessions[ns] = LiveSession("sim_graph", overrides, d / "logs")
    results = {}
    with sessions["/s2l"] as a, sessions["/rig2"] as b:
        with concurrent.futures.ThreadPoolExecutor(2) as pool:
            running = {ns: pool.submit(s.regrasp, "bar", 240) for ns, s in (("/s2l", a), ("/rig2", b))}
            results = {ns: f.result() for ns, f in running.items()}
        for s in (a, b):
            s.stop_recorder()
    for ns, session in sessions.items():
        r = results[ns]
        assert r.success, (ns, r.message)
        side = 1 if rigs[ns]["payload_position"].startswith("+") else -1
        # its own payload's side, more than a cell off the centre: crosstalk with the other rig
        # (payload on the other side) would pull the estimate across; the cell is make paper's
        assert side * r.offset > 1.0, f"{ns} decoded {r.label} ({r.offset:+.2f}) for {rigs[ns]['payload_position']}"
        assert [e.trial_id for e in session.estimates] == [r.trial_id], (ns, [e.trial_id for e in session.estimates])
        assert set(session.exit_codes.values()) == {0}, (ns, session.exit_codes)

        bags = sorted(p.parent for p in (tmp_path / ns.strip("/") / "bags").glob("**/metadata.yaml"))
        assert len(bags) == 1, bags
        got = read_rosbags(bags[0])
        foreign = [t for t in got if not t.startswith(ns + "/") and t != "/diagnostics"]
        assert foreign == [], f"{ns}'s recording holds {foreign}"
        assert {e.trial_id for e in got[f"{ns}/trial/events"]} == {r.trial_id}
        truth = got[f"{ns}/sim/truth"]
        assert truth[0].label == rigs[ns]["payload_position"]          # its own payload (before the regrasp)
        assert {m.payload_mass_g for m in truth} == {60.0} and all(side * float(m.label) >= 0 for m in truth)
        goals = got[f"{ns}/task/goals"]
        assert [g.action for g in goals] == [f"{ns}/regrasp"] * 2
        assert yaml.safe_load(goals[-1].result)["trial_id"] == r.trial_id
        # each rig_sim is alone on its clock (it reports another publisher there as an error)
        sims = [s for m in got["/diagnostics"] for s in m.status
                if s.name == "rig_sim: simulation" and s.hardware_id == str(tmp_path / ns.strip("/") / "maestro")]
        assert sims and not any("other publisher" in s.message for s in sims), sims[-1]
        clocks = {kv.value for s in sims for kv in s.values if kv.key == "clock_topic"}
        assert clocks == {"/clock" if ns == "/s2l" else "/rig2/clock"}


def test_an_unsure_estimate_regrasps_shakes_again_and_fuses(readout, tmp_path):
    """Re-shake when unsure, live: with an error rate no calibration of 28 trials can reach
    (confidence <= 1 - 1/29 < 0.999) the sequencer re-grasps and shakes a second time; the result
    is Fisher's fusion of the two ComEstimates that came over DDS, and the recording holds both
    trials."""
    from s2l_inference.core.reshake import fuse

    overrides = {"container": "bar", "payload_mass_g": 60.0, "payload_position": "+3", "seed": 4,
                 "rate_factor": RATE, "render": "off", "camera": False, "readout": str(readout / "bar.npz"),
                 "max_shakes": 2, "reshake_error_rate": 0.001, "bag_dir": str(tmp_path / "bags"),
                 "maestro_port": str(tmp_path / "maestro"), "viz_port": free_port()}
    feedback = []
    with LiveSession("sim_graph", overrides, tmp_path / "logs") as session:
        session.wait_until_recorded()
        r = session.regrasp("bar", timeout=180, on_feedback=feedback.append)
        session.stop_recorder()
    assert r.success, r.message
    assert r.shakes == 2 and "2 shakes fused" in r.message
    ests = [e for e in session.estimates if not e.provisional]
    assert [e.trial_id for e in ests] == [r.trial_id, r.trial_id + "-s2"]
    assert all(e.status == "ok" and len(e.target_p_values) == len(e.target_labels) == 9 for e in ests)
    fused = fuse(ests[0].target_labels, [e.target_p_values for e in ests], [e.target_distances for e in ests])
    assert r.label == fused.label and r.confidence == pytest.approx(fused.confidence, abs=1e-6)
    assert r.offset == pytest.approx((ests[0].offset + ests[1].offset) / 2, abs=1e-5)
    assert r.offset > 1.5, f"o = +3 decoded as {r.label} ({r.offset:+.2f})"   # its side, beyond the 1-cell class
    states = [f.state for f in feedback]
    assert states.count("SHAKE") == 2 and states.count("GRASP") == 2
    assert states[states.index("INFER") + 1:states.index("INFER") + 5] == ["RELEASE", "APPROACH", "GRASP", "LIFT"]
    bags = sorted(p.parent for p in (tmp_path / "bags").glob("**/metadata.yaml"))
    got = read_rosbags(bags[-1])
    assert [e.trial_id for e in got["/s2l/trial/events"]] == [r.trial_id] * 3 + [r.trial_id + "-s2"] * 3
    assert set(session.exit_codes.values()) == {0}, session.exit_codes

"""The sequencer state machine (ROS-free): the paper's Task III order, timeouts -> ABORT, the
shake's TrialEvents, and the primitives file validation."""
from __future__ import annotations

import math

import pytest

from s2l_inference.core.reshake import fuse
from s2l_tasks.primitives import PrimitivesError, load_primitives
from s2l_tasks.sequencer import Estimate, Finished, PublishEvent, ReshakePolicy, SendMotion, Sequencer, StateChange


@pytest.fixture
def prims():
    return load_primitives()


def run(seq, actions, t, until, dt=0.01, estimate=None, tilt=None):
    """Tick the machine on a fake clock; feed the estimate when INFER is reached."""
    log = list(actions)
    while t < until and seq.busy:
        t += dt
        if tilt is not None:
            seq.on_tilt(tilt(seq))
        if estimate is not None and seq.state == "INFER":
            seq.on_estimate(estimate(seq))
        log += seq.tick(t)
    return t, log


def states(log):
    return [a.state for a in log if isinstance(a, StateChange)]


def test_regrasp_visits_the_papers_states_in_order(prims):
    seq = Sequencer(prims)
    est = lambda s: Estimate(s.trial_id, "ok", "+4", 3.9, 0.8)  # noqa: E731
    regrasped = {"yes": False}

    def tilt_fn(s):  # the rig's tilt: 43.15 deg until the regrasp, 21.51 deg after it
        regrasped["yes"] |= s.state == "REGRASP"
        return 21.51 if regrasped["yes"] else 43.15

    t, log = run(seq, seq.start_regrasp(0.0, "trial-1"), 0.0, 60.0, estimate=est, tilt=tilt_fn)
    assert states(log) == ["STANDBY", "APPROACH", "GRASP", "LIFT", "SHAKE", "RINGDOWN", "INFER", "RELEASE",
                           "REPOSITION", "REGRASP", "LIFT", "DONE"]
    assert isinstance(log[-1], Finished) and log[-1].success
    o = seq.outcome
    assert (o.label, o.offset, o.margin) == ("+4", 3.9, 0.8)
    assert o.tilt_before_deg == 43.15 and o.tilt_after_deg == 21.51
    reposition = [a for a in log if isinstance(a, SendMotion) and a.primitive.name == "reposition[+4]"]
    assert len(reposition) == 1


def test_shake_events_frame_the_impulse_and_the_window(prims):
    seq = Sequencer(prims)
    t, log = run(seq, seq.start_regrasp(0.0, "t1"), 0.0, 60.0,
                 estimate=lambda s: Estimate(s.trial_id, "ok", "+4", 4.0, 1.0))
    events = {e.kind: e for e in log if isinstance(e, PublishEvent)}
    shake = [a for a in log if isinstance(a, SendMotion) and a.primitive.name == "shake"][0]
    assert events["SHAKE_START"].stamp == shake.start
    assert events["SHAKE_END"].stamp == pytest.approx(shake.start + 0.20)
    assert events["WINDOW_END"].stamp == pytest.approx(events["SHAKE_END"].stamp + prims.ringdown_s)
    assert all(e.trial_id == "t1" for e in events.values())
    assert "ABORTED" not in events


def test_missing_estimate_times_out_into_abort_with_safe_hold(prims):
    seq = Sequencer(prims)
    t, log = run(seq, seq.start_regrasp(0.0, "t2"), 0.0, 60.0)   # no estimate ever arrives
    assert states(log)[-2:] == ["INFER", "ABORT"]
    assert "timeout in INFER" in seq.detail
    aborted = [e for e in log if isinstance(e, PublishEvent) and e.kind == "ABORTED"]
    assert len(aborted) == 1 and aborted[0].trial_id == "t2"
    hold = [a for a in log if isinstance(a, SendMotion)][-1]
    assert hold.primitive.name == "hold" and hold.points[0][hold.names.index("shake")] == 0.0
    assert isinstance(log[-1], Finished) and not log[-1].success and not seq.busy


def test_estimate_without_result_aborts_with_its_status(prims):
    seq = Sequencer(prims)
    _, log = run(seq, seq.start_regrasp(0.0, "t3"), 0.0, 60.0,
                 estimate=lambda s: Estimate(s.trial_id, "gap: 40 samples lost", "", math.nan, math.nan))
    assert seq.state == "ABORT" and "gap: 40 samples lost" in seq.detail


def test_estimate_of_another_trial_is_ignored(prims):
    seq = Sequencer(prims)
    _, log = run(seq, seq.start_regrasp(0.0, "mine"), 0.0, 60.0,
                 estimate=lambda s: Estimate("other", "ok", "+4", 4.0, 1.0))
    assert seq.state == "ABORT" and "timeout in INFER" in seq.detail


def test_collect_repeats_trials_with_their_ids(prims):
    seq = Sequencer(prims)
    _, log = run(seq, seq.start_collect(0.0, ["a", "b", "c"]), 0.0, 120.0)
    assert seq.state == "DONE" and isinstance(log[-1], Finished) and log[-1].success
    ends = [e.trial_id for e in log if isinstance(e, PublishEvent) and e.kind == "WINDOW_END"]
    assert ends == ["a", "b", "c"] == seq.outcome.completed
    assert states(log).count("SHAKE") == 3 and "INFER" not in states(log)


def test_busy_sequencer_refuses_a_second_goal(prims):
    seq = Sequencer(prims)
    seq.start_regrasp(0.0, "x")
    with pytest.raises(RuntimeError, match="busy"):
        seq.start_regrasp(0.1, "y")


def test_bad_primitives_files_name_the_problem(tmp_path):
    bad = tmp_path / "p.yaml"
    bad.write_text("version: 1\nprimitives:\n  standby: [{t: 1.0, elbow: 0.3}]\n")
    with pytest.raises(PrimitivesError, match="lacks approach"):
        load_primitives(bad)
    good = load_primitives().source
    text = open(good).read().replace("  INFER: 10.0\n", "")
    bad.write_text(text)
    with pytest.raises(PrimitivesError, match="missing: INFER"):
        load_primitives(bad)
    bad.write_text(open(good).read().replace("{t: 0.6, gripper: 1.2}", "{t: 0.6, elbow: 1.2}"))
    with pytest.raises(PrimitivesError, match="unknown servo"):
        load_primitives(bad)
    with pytest.raises(PrimitivesError, match="not found"):
        load_primitives(tmp_path / "nope.yaml")


def test_servo_bus_lost_during_a_goal_aborts_the_trial(prims):
    """servo_driver lost the Maestro (its trajectory was dropped): the running trial is ABORTED
    with the reason, never completed as if the arm had moved."""
    from s2l_tasks.sequencer import ServoBus

    seq = Sequencer(prims)
    seq.on_servo_bus(ServoBus(True, 1, "connected"))
    actions = seq.start_collect(0.0, ["a", "b"])
    t, log = run(seq, actions, 0.0, 3.0)           # into the first trial's motions
    assert seq.busy and seq.trial_id == "a"
    seq.on_servo_bus(ServoBus(False, 1, "disconnected: Maestro write failed: [Errno 5] Input/output error"))
    t, more = run(seq, [], t, t + 1.0)
    assert seq.state == "ABORT" and "servo bus lost: disconnected: Maestro write failed" in seq.detail
    aborted = [e for e in more if isinstance(e, PublishEvent) and e.kind == "ABORTED"]
    assert [e.trial_id for e in aborted] == ["a"] and "servo bus lost" in aborted[0].detail
    assert isinstance(more[-1], Finished) and not more[-1].success and seq.outcome.completed == []


def test_servo_bus_reconnected_between_reports_aborts_too(prims):
    """A loss shorter than the reports' spacing still shows as a new connect: abort."""
    from s2l_tasks.sequencer import ServoBus

    seq = Sequencer(prims)
    seq.on_servo_bus(ServoBus(True, 3, "connected"))
    t, log = run(seq, seq.start_collect(0.0, ["a"]), 0.0, 8.0)   # past the ringdown's start
    seq.on_servo_bus(ServoBus(True, 4, "connected"))
    t, more = run(seq, [], t, t + 1.0)
    assert seq.state == "ABORT" and "reconnected during the goal (1 reconnect(s))" in seq.detail


def test_a_bus_back_before_the_goal_or_never_reported_is_fine(prims):
    from s2l_tasks.sequencer import ServoBus

    seq = Sequencer(prims)
    seq.on_servo_bus(ServoBus(False, 1, "disconnected"))
    seq.on_servo_bus(ServoBus(True, 2, "connected"))          # lost and back while idle
    _, log = run(seq, seq.start_collect(0.0, ["a", "b"]), 0.0, 120.0)
    assert seq.state == "DONE" and seq.outcome.completed == ["a", "b"]
    unwatched = Sequencer(prims)                               # no servo_driver: not watched
    _, log = run(unwatched, unwatched.start_collect(0.0, ["a"]), 0.0, 60.0)
    assert unwatched.state == "DONE" and unwatched.bus_problem() is None


# ------------------------------------------------------------------------------ re-shake when unsure
CELLS = ("+2", "+3", "+4")


def calibrated(trial_id, label, offset, p_values, confidence):
    """An Estimate of a calibrated readout among three cells."""
    dist = tuple(abs(offset - float(c)) for c in CELLS)
    return Estimate(trial_id, "ok", label, offset, 0.3, confidence, CELLS, dist, p_values)


def unsure_then(sure_from: int):
    """Estimates that are unsure (confidence 0.6) until shake ``sure_from`` (1-based)."""
    seen = []

    def est(s):
        if s.trial_id not in seen:
            seen.append(s.trial_id)
        k = seen.index(s.trial_id) + 1
        if k >= sure_from:
            return calibrated(s.trial_id, "+4", 3.9, (0.01, 0.02, 0.9), 0.98)
        return calibrated(s.trial_id, "+4", 3.6, (0.01, 0.4, 0.6), 0.6)
    return est, seen


def test_unsure_estimate_regrasps_and_shakes_again_then_fuses(prims):
    seq = Sequencer(prims, ReshakePolicy(max_shakes=3, error_rate=0.1, regrasp=True))
    est, seen = unsure_then(sure_from=2)
    _, log = run(seq, seq.start_regrasp(0.0, "g1"), 0.0, 120.0, estimate=est)
    assert states(log) == ["STANDBY", "APPROACH", "GRASP", "LIFT", "SHAKE", "RINGDOWN", "INFER",
                           "RELEASE", "APPROACH", "GRASP", "LIFT", "SHAKE", "RINGDOWN", "INFER",
                           "RELEASE", "REPOSITION", "REGRASP", "LIFT", "DONE"]
    assert seen == ["g1", "g1-s2"]
    o = seq.outcome
    assert o.trial_ids == ["g1", "g1-s2"] == o.completed and o.shakes == 2
    fused = fuse(CELLS, [(0.01, 0.4, 0.6), (0.01, 0.02, 0.9)])
    assert o.label == "+4" and o.confidence == pytest.approx(fused.confidence) and o.confidence >= 0.9
    assert o.offset == pytest.approx((3.6 + 3.9) / 2) and math.isnan(o.margin)
    starts = [e.trial_id for e in log if isinstance(e, PublishEvent) and e.kind == "SHAKE_START"]
    assert starts == ["g1", "g1-s2"]
    assert "2 shakes fused" in seq.detail


def test_reshake_stops_at_max_shakes_and_can_keep_the_grasp(prims):
    seq = Sequencer(prims, ReshakePolicy(max_shakes=3, error_rate=0.1, regrasp=False))
    est, seen = unsure_then(sure_from=99)   # never sure
    _, log = run(seq, seq.start_regrasp(0.0, "g2"), 0.0, 120.0, estimate=est)
    assert seen == ["g2", "g2-s2", "g2-s3"] and seq.outcome.shakes == 3
    assert states(log) == ["STANDBY", "APPROACH", "GRASP", "LIFT", "SHAKE", "RINGDOWN", "INFER",
                           "SHAKE", "RINGDOWN", "INFER", "SHAKE", "RINGDOWN", "INFER",
                           "RELEASE", "REPOSITION", "REGRASP", "LIFT", "DONE"]
    assert seq.outcome.confidence < 0.9 and seq.state == "DONE"


def test_no_reshake_when_sure_single_shot_or_uncalibrated(prims):
    for policy, estimate in ((ReshakePolicy(max_shakes=3), unsure_then(sure_from=1)[0]),
                             (ReshakePolicy(max_shakes=1), unsure_then(sure_from=99)[0]),
                             (ReshakePolicy(max_shakes=3), lambda s: Estimate(s.trial_id, "ok", "+4", 3.6, 0.2))):
        seq = Sequencer(prims, policy)
        _, log = run(seq, seq.start_regrasp(0.0, "g3"), 0.0, 60.0, estimate=estimate)
        assert states(log).count("SHAKE") == 1 and seq.state == "DONE" and seq.outcome.shakes == 1


def test_a_reshake_without_estimate_keeps_the_decision_and_collect_never_reshakes(prims):
    """A re-shake whose window gave no estimate (here rejected as OOD) does not throw away the
    first shake's answer: the goal goes on with it and says why there was no fusion."""
    seq = Sequencer(prims, ReshakePolicy(max_shakes=3))

    def est(s):
        if s.trial_id == "g4":
            return calibrated("g4", "+4", 3.6, (0.01, 0.4, 0.6), 0.6)
        return Estimate(s.trial_id, "ood: score 9 > threshold 2", "", math.nan, math.nan)
    _, log = run(seq, seq.start_regrasp(0.0, "g4"), 0.0, 120.0, estimate=est)
    assert seq.state == "DONE" and seq.outcome.label == "+4" and seq.outcome.shakes == 1
    assert "re-shake 2 gave no estimate (ood: score 9" in seq.detail
    assert states(log).count("SHAKE") == 2 and "REPOSITION" in states(log)
    seq = Sequencer(prims, ReshakePolicy(max_shakes=3))
    _, log = run(seq, seq.start_collect(0.0, ["a", "b"]), 0.0, 120.0)
    assert states(log).count("SHAKE") == 2 and seq.outcome.completed == ["a", "b"]


def test_a_reshake_estimate_that_cannot_be_fused_is_decided_alone(prims):
    """The readout swapped mid-goal for an uncalibrated one: the re-shake's estimate has no
    p-values; the sequencer neither crashes nor fuses it with the first, and stops re-shaking."""
    seq = Sequencer(prims, ReshakePolicy(max_shakes=3))

    def est(s):
        if s.trial_id == "g5":
            return calibrated("g5", "+4", 3.6, (0.01, 0.4, 0.6), 0.6)
        return Estimate(s.trial_id, "ok", "+3", 3.2, 0.4)          # uncalibrated
    _, log = run(seq, seq.start_regrasp(0.0, "g5"), 0.0, 120.0, estimate=est)
    assert seq.state == "DONE" and seq.outcome.label == "+3" and seq.outcome.shakes == 2
    assert states(log).count("SHAKE") == 2


def test_reshake_policy_validates():
    with pytest.raises(ValueError, match="max_shakes must be 1..5"):
        ReshakePolicy(max_shakes=0)
    with pytest.raises(ValueError, match="error rate"):
        ReshakePolicy(error_rate=1.5)

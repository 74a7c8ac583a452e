"""inference_node as its own process (the `ros2 run` executable) over real DDS, fed SensorBlocks
and TrialEvents built from simulated trials, published as fast as DDS takes them (the node
goes by stamps and sample indices, not by pacing)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from model_edits import edited_copy, reverse_channels
from s2l_common.contract import ABORTED, SHAKE_END
from s2l_inference.core import ModelFileError, Readout
from sim_streams import BLOCK, bending_trial

pytestmark = pytest.mark.ros

LOAD = "/s2l/inference/load_readout"


class Rig:
    """Publishers + the estimate collector, matched with the node before anything is sent."""

    def __init__(self, ros, streams):
        from s2l_msgs.msg import ComEstimate, SensorBlock, TrialEvent
        from s2l_msgs.srv import LoadReadout

        self.ros, self.streams = ros, streams
        self.estimates = ros.collect(ComEstimate, "/s2l/com/estimate")
        self.blocks = ros.publisher(SensorBlock, "/s2l/bending/raw")
        self.events = ros.publisher(TrialEvent, "/s2l/trial/events")
        self.client = ros.node.create_client(LoadReadout, LOAD)

    def wait_for_node(self) -> None:
        ros = self.ros
        assert ros.spin_until(lambda: self.blocks.get_subscription_count() > 0
                              and self.events.get_subscription_count() > 0
                              and ros.node.count_publishers("/s2l/com/estimate") > 0
                              and self.client.service_is_ready(), timeout=30), "node not discovered"

    def estimate(self, trial_id: str, timeout: float = 20.0):
        assert self.ros.spin_until(lambda: any(e.trial_id == trial_id for e in self.estimates),
                                   timeout=timeout), f"no ComEstimate for {trial_id}"
        return next(e for e in self.estimates if e.trial_id == trial_id)

    def send_events(self, *events) -> None:
        for e in events:
            self.events.publish(e)

    def send_blocks(self, msgs) -> None:
        for m in msgs:
            self.blocks.publish(m)
            self.ros.executor.spin_once(timeout_sec=0)

    def run_trial(self, trial, trial_id: str, **block_kw):
        self.send_events(self.streams.event(trial, SHAKE_END, trial_id))
        self.send_blocks(self.streams.blocks(trial, **block_kw))
        return self.estimate(trial_id)

    def load(self, path) -> object:
        from s2l_msgs.srv import LoadReadout

        future = self.client.call_async(LoadReadout.Request(path=str(path)))
        assert self.ros.spin_until(future.done, timeout=20)
        return future.result()


def test_estimates_held_out_trials_and_reports_a_gap(ros, bar, models, held_out):
    paths, readouts = models
    proc = ros.launch("s2l_inference", "inference_node", readout=str(paths["summary"]),
                      candidates="-3,+3")
    rig = Rig(ros, bar)
    rig.wait_for_node()
    for i, tr in enumerate(held_out[:2]):
        est = rig.run_trial(tr, f"held-out-{i}")
        expected = readouts["summary"].predict_one(bending_trial(bar, tr))
        assert est.status == "ok", est.status
        assert est.label == tr.spec.label
        assert est.offset == pytest.approx(expected[0], rel=1e-6) and (est.offset > 0) == (tr.spec.label == "+3")
        assert list(est.output) == pytest.approx(list(expected), rel=1e-6, abs=1e-6)
        assert list(est.target_labels) == ["-3", "+3"] and len(est.target_distances) == 2
        assert est.margin > 0 and 0 < est.compute_ms < 50
        assert (est.sensing, est.representation) == ("bending", "summary")
        assert est.model_id.startswith("bar60_summary-")
        last = tr.start_sample + tr.window_start_step + 2999
        assert est.header.stamp.sec * 10**9 + est.header.stamp.nanosec == bar.sample_ns(last)

    tr = held_out[2]
    k = tr.window_start_step // BLOCK + 60
    est = rig.run_trial(tr, "with-gap", skip={k, k + 1})
    assert est.status == f"gap: 40 samples lost at index {tr.start_sample + k * BLOCK}"
    assert est.label == "" and math.isnan(est.offset)

    tr = held_out[3]
    rig.send_events(bar.event(tr, SHAKE_END, "aborted-one"))
    rig.send_blocks(list(bar.blocks(tr))[:40])
    rig.send_events(bar.event(tr, ABORTED, "aborted-one", detail="operator stop"))
    assert rig.estimate("aborted-one").status == "aborted: operator stop"
    out = ros.stop(proc)
    assert proc.returncode == 0, out


def test_load_readout_service_reloads_keeps_open_windows_and_rejects_corrupt(ros, bar, models, held_out, tmp_path):
    paths, readouts = models
    ros.launch("s2l_inference", "inference_node", readout=str(paths["summary"]), candidates="-3,+3")
    rig = Rig(ros, bar)
    rig.wait_for_node()

    reply = rig.load(paths["raw"])
    assert reply.ok, reply.message
    assert reply.model_id.startswith("bar60_raw-") and "raw" in reply.message

    bad = tmp_path / "corrupt.npz"
    bad.write_bytes(paths["summary"].read_bytes()[:1000])
    with pytest.raises(ModelFileError) as why:
        Readout.load(bad)
    reply = rig.load(bad)
    assert not reply.ok and reply.message == str(why.value) and reply.model_id == ""

    # reversed channel order in the metadata, arrays untouched: refused by the model checksum
    edited = edited_copy(paths["summary"], tmp_path / "edited" / "bar60_summary.npz", reverse_channels,
                         resign=False)
    with pytest.raises(ModelFileError, match="metadata does not match its checksum") as why:
        Readout.load(edited)
    reply = rig.load(edited)
    assert not reply.ok and reply.message == str(why.value) and reply.model_id == ""

    # the raw readout is still active; reloading the summary readout while this trial's window
    # is open does not change the readout the trial finishes with
    tr = held_out[1]
    blocks = list(bar.blocks(tr))
    half = tr.window_start_step // BLOCK + 70
    rig.send_events(bar.event(tr, SHAKE_END, "reload-mid-window"))
    rig.send_blocks(blocks[:half])
    assert rig.load(paths["summary"]).ok
    rig.send_blocks(blocks[half:])
    est = rig.estimate("reload-mid-window")
    assert est.status == "ok" and est.representation == "raw" and est.model_id.startswith("bar60_raw-")
    assert est.label == "+3"

    est = rig.run_trial(held_out[2], "after-reload")  # later on the sim clock
    assert est.status == "ok" and est.representation == "summary" and est.label == "-3"


def test_corrupt_model_at_start_up_starts_and_says_why(ros, bar, held_out, tmp_path):
    bad = tmp_path / "garbage.npz"
    bad.write_bytes(b"not a model")
    with pytest.raises(ModelFileError) as why:
        Readout.load(bad)
    proc = ros.launch("s2l_inference", "inference_node", readout=str(bad))
    rig = Rig(ros, bar)
    rig.wait_for_node()
    rig.send_events(bar.event(held_out[0], SHAKE_END, "no-model"))
    est = rig.estimate("no-model")
    assert est.status == f"no readout loaded: {why.value}"
    out = ros.stop(proc)
    assert proc.returncode == 0 and str(why.value) in out


def test_block_longer_than_the_buffer_says_the_window_was_overwritten(ros, bar, models, held_out):
    """One valid 10 000-sample block after SHAKE_END through a 4 s (4000-sample) ring: the
    window's samples were overwritten by the block's own later ones, so no estimate."""
    paths, _ = models
    ros.launch("s2l_inference", "inference_node", readout=str(paths["summary"]), buffer_s=4.0)
    rig = Rig(ros, bar)
    rig.wait_for_node()
    tr = held_out[0]
    msg, _ = bar.long_block(tr, 10_000)
    rig.send_events(bar.event(tr, SHAKE_END, "long-block"))
    rig.send_blocks([msg])
    est = rig.estimate("long-block")
    start = tr.start_sample + tr.shake_end_step
    assert est.status == (f"window starts before the oldest buffered bending sample (needs index {start}, "
                          f"oldest buffered {tr.start_sample + 6000}; buffer_s=4): its samples were "
                          "overwritten by newer ones"), est.status
    assert est.label == "" and math.isnan(est.offset)


def test_invalid_parameter_refuses_to_start_naming_it(ros):
    proc = ros.launch("s2l_inference", "inference_node", buffer_s=0.1)
    proc.wait(timeout=30)
    out = proc.stdout.read()
    assert proc.returncode == 2
    assert "buffer_s" in out and "[1, 600]" in out


def test_a_sample_index_jump_is_reported_as_a_jump_not_as_lost_samples(ros, bar, models, held_out):
    """Blocks whose counter jumps by 2**62 while the stamps go on: /diagnostics reported
    samples_lost = 4.6e18; now one index jump, and samples_lost only what the time allows."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    paths, _ = models
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    proc = ros.launch("s2l_inference", "inference_node", readout=str(paths["summary"]))
    rig = Rig(ros, bar)
    rig.wait_for_node()
    blocks = list(bar.blocks(held_out[0]))
    for m in blocks[60:]:
        m.first_sample_index += 2**62      # the stamps (sample times) stay as they are
    rig.send_blocks(blocks[:40] + blocks[42:])   # 2 blocks (40 samples) lost, then the jump

    def values():
        for d in reversed(diags):
            for st in d.status:
                if st.name == "inference_node: readout":
                    v = {kv.key: kv.value for kv in st.values}
                    if int(v["blocks_received"]) == len(blocks) - 2:
                        return v, st.level
        return None

    assert ros.spin_until(lambda: values() is not None, timeout=20), ros.stop(proc)
    v, level = values()
    assert (v["gaps"], v["samples_lost"]) == ("2", "40"), v
    assert v["index_jumps"] == "1", v
    assert level == DiagnosticStatus.WARN
    out = ros.stop(proc)
    assert proc.returncode == 0, out


def test_anytime_provisional_then_final_estimates_over_dds(ros, bar, models, held_out):
    """With an anytime ladder the node publishes a provisional estimate per shorter window and
    then the trial's decision; nothing of the trial after it."""
    paths, _ = models
    ros.launch("s2l_inference", "inference_node", readout=str(paths["calibrated"]), candidates="-3,+3",
               anytime_readouts=f"{paths['rung1']},{paths['rung2']}", anytime_confidence=1.0)   # never early
    rig = Rig(ros, bar)
    rig.wait_for_node()
    tr = held_out[0]
    rig.send_events(bar.event(tr, SHAKE_END, "any-1"))
    rig.send_blocks(bar.blocks(tr))
    assert ros.spin_until(lambda: sum(e.trial_id == "any-1" for e in rig.estimates) >= 3, timeout=20)
    got = [(round(e.window_s, 3), e.provisional) for e in rig.estimates if e.trial_id == "any-1"]
    assert got == [(1.0, True), (2.0, True), (3.0, False)], got
    final = [e for e in rig.estimates if e.trial_id == "any-1"][-1]
    assert final.status == "ok" and final.label == "-3" and 0 <= final.confidence < 1


def test_online_update_over_dds_saves_each_update_and_decodes_with_it(ros, bar, models, held_out, tmp_path):
    """online_update: a labelled trial (TrialEvent.label, as CollectTrials publishes them) is
    decoded, then added to the readout; the update is saved beside nothing of the user's (a new
    file in online_update_dir, its lineage naming the trial) and the next trial is decoded by it,
    under the file's id. Combined with an anytime ladder the node refuses to start."""
    paths, readouts = models
    ros.launch("s2l_inference", "inference_node", readout=str(paths["summary"]), candidates="-3,+3",
               online_update=True, online_update_dir=str(tmp_path))
    rig = Rig(ros, bar)
    rig.wait_for_node()
    a, b = held_out[:2]
    ev = bar.event(a, SHAKE_END, "collect-1")
    ev.label = str(a.spec.label)
    rig.send_events(ev)
    rig.send_blocks(bar.blocks(a))
    first = rig.estimate("collect-1")
    assert first.status == "ok" and first.model_id.startswith("bar60_summary-")
    saved = tmp_path / "bar60_summary.update1.npz"
    assert ros.spin_until(saved.exists, timeout=10), sorted(tmp_path.iterdir())
    up = Readout.load(saved)
    assert up.lineage[0]["added_trial_ids"] == ["collect-1"] and len(up.train_trial_ids) == 9
    offline = readouts["summary"].update_labels([bending_trial(bar, a)])
    np.testing.assert_allclose(up.coef_, offline.coef_, rtol=0, atol=1e-9)
    second = rig.run_trial(b, "after-update")
    assert second.model_id.startswith("bar60_summary.update1-") and second.status == "ok"
    assert list(second.output) == pytest.approx(list(up.predict_one(bending_trial(bar, b))), rel=1e-6, abs=1e-6)
    assert paths["summary"].exists() and Readout.load(paths["summary"]).lineage == []   # the user's file as it was

    proc = ros.launch("s2l_inference", "inference_node", readout=str(paths["calibrated"]), online_update=True,
                      anytime_readouts=str(paths["rung1"]))
    proc.wait(timeout=30)
    out = proc.stdout.read()
    assert proc.returncode == 2 and "online_update and anytime_readouts cannot be combined" in out


def test_fused_bending_and_camera_readout_over_dds(ros, bar, models, held_out):
    """A fused readout (s2l-train --sensing both) live: the node decodes a trial from both the
    gauges' SensorBlocks and the camera's MarkerFrames, as the core does offline."""
    from s2l_msgs.msg import MarkerFrame
    from sim_streams import camera_trial

    paths, readouts = models
    ros.launch("s2l_inference", "inference_node", readout=str(paths["fused"]), candidates="-3,+3")
    rig = Rig(ros, bar)
    frames = ros.publisher(MarkerFrame, "/s2l/camera/markers")
    rig.wait_for_node()
    assert ros.spin_until(lambda: frames.get_subscription_count() > 0, timeout=30)
    tr = held_out[1]
    rig.send_events(bar.event(tr, SHAKE_END, "fused-1"))
    for m in bar.frames(tr):
        frames.publish(m)
        ros.executor.spin_once(timeout_sec=0)
    rig.send_blocks(bar.blocks(tr))
    est = rig.estimate("fused-1")
    expected = readouts["fused"].predict_one((bending_trial(bar, tr), camera_trial(bar, tr)))
    assert est.status == "ok" and est.sensing == "bending+camera" and est.label == tr.spec.label
    assert list(est.output) == pytest.approx(list(expected), rel=1e-6, abs=1e-6)

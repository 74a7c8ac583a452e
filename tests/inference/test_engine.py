"""The ROS-free inference engine on simulated trials: window completion by sample index, the
window checks and their status strings, reload during an open window, abort. The expected
outputs come from the readout core applied to the same samples (s2l_inference.core)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from model_edits import edited_copy, reverse_channels
from s2l_common.contract import ABORTED, SHAKE_END
from s2l_inference.core import ModelFileError, Readout, S2LError
from s2l_inference.engine import NO_READOUT, InferenceEngine
from s2l_inference.sample_ring import SampleRing
from s2l_inference.windows import marker_channel_names
from sim_streams import BLOCK, bending_trial, camera_trial


def engine(paths=None, which="summary", **kw):
    kw.setdefault("candidates", ("-3", "+3"))
    eng = InferenceEngine(**kw)
    if paths is not None:
        eng.load(str(paths[which]))
    return eng


def feed(eng, msgs):
    out = []
    for m in msgs:
        out += eng.add_block(m) if hasattr(m, "num_samples") else eng.add_frame(m)
    return out


def window_start_block(tr) -> int:
    return tr.window_start_step // BLOCK


def test_window_completes_on_its_last_sample_and_matches_the_core(bar, models, held_out):
    paths, readouts = models
    eng = engine(paths)
    tr = held_out[0]
    assert eng.event(bar.event(tr, SHAKE_END, "t1")) == []
    blocks = list(bar.blocks(tr))
    last_sample = tr.start_sample + tr.window_start_step + 3000 - 1
    k_last = next(k for k, b in enumerate(blocks)
                  if b.first_sample_index <= last_sample < b.first_sample_index + BLOCK)
    assert feed(eng, blocks[:k_last]) == [], "estimate before the window's last sample arrived"
    (res,) = feed(eng, [blocks[k_last]])
    assert res.status == "ok" and res.trial_id == "t1"
    expected = readouts["summary"].predict_one(bending_trial(bar, tr))
    np.testing.assert_array_equal(res.output, expected)
    assert res.label == tr.spec.label == "-3"
    assert res.offset == expected[0] < 0
    assert res.target_labels == ("-3", "+3") and len(res.target_distances) == 2
    assert res.margin == pytest.approx(abs(res.target_distances[1] - res.target_distances[0]))
    assert res.stamp_ns == bar.sample_ns(last_sample)
    assert 0 < res.compute_ms < 50
    assert res.model_id == f"bar60_summary-{Readout.load(paths['summary']).metadata['model_sha256'][:12]}"
    assert (res.sensing, res.representation) == ("bending", "summary")
    assert feed(eng, blocks[k_last + 1:]) == [] and not eng.open


def test_replay_order_shake_end_after_the_data_gives_the_same_estimate(bar, models, held_out):
    paths, _ = models
    tr = held_out[1]
    live = engine(paths)
    live.event(bar.event(tr, SHAKE_END, "t"))
    (a,) = feed(live, bar.blocks(tr))
    replay = engine(paths)
    assert feed(replay, bar.blocks(tr)) == []
    (b,) = replay.event(bar.event(tr, SHAKE_END, "t"))
    assert a.status == b.status == "ok" and a.label == "+3"
    np.testing.assert_array_equal(a.output, b.output)
    assert a.stamp_ns == b.stamp_ns


def test_delay_starts_the_window_mid_block_by_stamp(bar, models, held_out):
    paths, readouts = models
    tr = held_out[0]
    eng = engine(paths, delay_s=0.007)  # a parameter override: 7 samples into a block
    eng.event(bar.event(tr, SHAKE_END, "t"))
    (res,) = feed(eng, bar.blocks(tr))
    start = tr.window_start_step + 7
    expected = readouts["summary"].predict_one(bending_trial(bar, tr, start=start))
    np.testing.assert_array_equal(res.output, expected)
    assert res.stamp_ns == bar.sample_ns(tr.start_sample + start + 2999)


def test_gap_inside_the_window_is_reported_with_its_index(bar, models, held_out):
    paths, _ = models
    tr = held_out[0]
    eng = engine(paths)
    k = window_start_block(tr) + 40
    eng.event(bar.event(tr, SHAKE_END, "gap"))
    (res,) = feed(eng, bar.blocks(tr, skip={k, k + 1}))
    assert res.status == f"gap: 40 samples lost at index {tr.start_sample + k * BLOCK}"
    assert res.label == "" and len(res.output) == 0 and math.isnan(res.offset)
    assert eng.rings["bending"].gaps == 1 and eng.rings["bending"].samples_lost == 40


def test_gap_outside_the_window_does_not_matter(bar, models, held_out):
    paths, _ = models
    tr = held_out[0]
    eng = engine(paths)
    eng.event(bar.event(tr, SHAKE_END, "t"))
    (res,) = feed(eng, bar.blocks(tr, skip={2, 3}))  # before the shake end
    assert res.status == "ok"


def test_nan_block_is_dropped_counted_and_named_in_the_status(bar, models, held_out):
    paths, _ = models
    tr = held_out[0]
    warnings = []
    eng = engine(paths, warn=warnings.append)
    k = window_start_block(tr) + 10

    def poison(j, x):
        if j == k:
            x[3, 5] = np.nan
        return x

    eng.event(bar.event(tr, SHAKE_END, "nan"))
    (res,) = feed(eng, bar.blocks(tr, edit=poison))
    first = tr.start_sample + k * BLOCK
    assert res.status == f"nan in window: bending block at index {first} ({BLOCK} samples) " \
                         "dropped: 1 non-finite values (NaN/inf)"
    assert eng.counters.blocks_dropped == 1 and any("dropped SensorBlock" in w for w in warnings)
    # the next trial is unaffected
    nxt = held_out[1]
    eng.event(bar.event(nxt, SHAKE_END, "next"))
    (ok,) = feed(eng, bar.blocks(nxt))
    assert ok.status == "ok" and ok.label == "+3"


def test_malformed_block_wrong_data_length(bar, models, held_out):
    paths, _ = models
    tr = held_out[0]
    eng = engine(paths)
    k = window_start_block(tr) + 5
    eng.event(bar.event(tr, SHAKE_END, "bad"))
    msgs = list(bar.blocks(tr))
    msgs[k].num_samples = BLOCK + 1  # the data no longer fits the header
    (res,) = feed(eng, msgs)
    first = msgs[k].first_sample_index
    # its header is not trusted: the samples are a gap, and the status says which block it was
    assert res.status == (f"gap: 20 samples lost at index {first}; malformed input: bending block "
                          f"at index {first} (21 samples) dropped: SensorBlock has 240 values for "
                          "21 samples x 12 channels")
    assert eng.counters.blocks_dropped == 1


def test_saturation_names_the_channel(bar, models, held_out):
    paths, _ = models
    tr = held_out[0]
    eng = engine(paths)
    k = window_start_block(tr) + 3

    def clip(j, x):
        if j == k:
            x[0, 4] = 9.9997  # the NI 9205's top code at +-10 V
        return x

    eng.event(bar.event(tr, SHAKE_END, "sat"))
    (res,) = feed(eng, bar.blocks(tr, edit=clip))
    assert res.status == f"saturated: {bar.channels[4]}"


def test_channel_names_checked_against_the_readout(bar, models, held_out):
    paths, _ = models
    tr = held_out[0]
    eng = engine(paths)
    eng.event(bar.event(tr, SHAKE_END, "ch"))
    renamed = list(bar.channels)
    renamed[2], renamed[3] = renamed[3], renamed[2]
    msgs = list(bar.blocks(tr))
    for m in msgs:
        m.channel_names = renamed
    (res,) = feed(eng, msgs)
    assert res.status.startswith("channels do not match readout (bending)")
    assert "different order" in res.status and renamed[2] in res.status
    # with the stream known, a model for other channels is refused at load time; old one stays
    before = eng.active
    with pytest.raises(S2LError, match="channels do not match readout"):
        eng.load(str(paths["raw"]))
    assert eng.active is before


def test_reload_during_an_open_window_keeps_the_readout_it_opened_with(bar, models, held_out):
    paths, readouts = models
    tr, nxt = held_out[0], held_out[1]
    eng = engine(paths, "summary")
    eng.event(bar.event(tr, SHAKE_END, "a"))
    msgs = list(bar.blocks(tr))
    half = window_start_block(tr) + 75
    assert feed(eng, msgs[:half]) == []
    eng.load(str(paths["raw"]))
    (a,) = feed(eng, msgs[half:])
    assert a.representation == "summary" and a.model_id.startswith("bar60_summary")
    np.testing.assert_array_equal(a.output, readouts["summary"].predict_one(bending_trial(bar, tr)))
    eng.event(bar.event(nxt, SHAKE_END, "b"))
    (b,) = feed(eng, bar.blocks(nxt))
    assert b.representation == "raw" and b.model_id.startswith("bar60_raw")
    np.testing.assert_allclose(b.output, readouts["raw"].predict_one(bending_trial(bar, nxt)), rtol=1e-12)


def test_corrupt_model_is_refused_and_the_old_one_stays(bar, models, tmp_path):
    paths, _ = models
    eng = engine(paths)
    before = eng.active
    bad = tmp_path / "bad.npz"
    bad.write_bytes(paths["summary"].read_bytes()[:500])
    with pytest.raises(ModelFileError) as err:
        eng.load(str(bad))
    with pytest.raises(ModelFileError) as direct:
        Readout.load(bad)
    assert str(err.value) == str(direct.value)
    assert eng.active is before


def test_edited_model_is_refused_and_a_different_model_gets_another_id(bar, models, tmp_path):
    """Reversed channel order or another delay in the metadata: refused by the model checksum
    (the old readout stays); re-signed, it is another model with another id."""
    paths, _ = models
    eng = engine(paths)
    before = eng.active
    for name, edit in [("channels", reverse_channels), ("delay", lambda m: m["window"].update(delay_s=0.2))]:
        bad = edited_copy(paths["summary"], tmp_path / name / "bar60_summary.npz", edit, resign=False)
        with pytest.raises(ModelFileError, match="metadata does not match its checksum"):
            eng.load(str(bad))
        assert eng.active is before
        other = edited_copy(paths["summary"], tmp_path / f"{name}-signed" / "bar60_summary.npz", edit,
                             resign=True)
        assert engine().load(str(other)).model_id != before.model_id
    same = tmp_path / "copy" / "bar60_summary.npz"
    same.parent.mkdir()
    same.write_bytes(paths["summary"].read_bytes())
    assert engine().load(str(same)).model_id == before.model_id   # the same file, the same id


def test_abort_cancels_the_window_and_answers(bar, models, held_out):
    paths, _ = models
    tr = held_out[0]
    eng = engine(paths)
    eng.event(bar.event(tr, SHAKE_END, "x"))
    msgs = list(bar.blocks(tr))
    feed(eng, msgs[:30])
    (res,) = eng.event(bar.event(tr, ABORTED, "x", detail="gripper slipped"))
    assert res.status == "aborted: gripper slipped" and res.label == ""
    assert feed(eng, msgs[30:]) == [] and not eng.open
    assert eng.event(bar.event(tr, SHAKE_END, "x")) == []  # a stale repeat is ignored


def test_window_before_the_oldest_buffered_sample(bar, models, held_out):
    paths, _ = models
    eng = engine(paths, buffer_s=4.0)
    first, second = held_out[0], held_out[1]
    feed(eng, bar.blocks(first))
    feed(eng, bar.blocks(second))  # 6.6 s of data through a 4 s ring
    (res,) = eng.event(bar.event(first, SHAKE_END, "old"))
    assert res.status.startswith("window starts before the oldest buffered bending sample")
    assert "buffer_s=4" in res.status


def test_block_longer_than_the_buffer_never_estimates_from_other_samples(bar, models, held_out):
    """One valid 200 000-sample block through the default 10 s (10 000-sample) ring: a window at
    its start was overwritten by the block's own later samples and must say so, never decode
    the samples that now sit at those ring positions; a window in the kept tail is exact."""
    from s2l_inference.core import Trial

    paths, readouts = models
    tr = held_out[0]
    msg, samples = bar.long_block(tr, 200_000)
    first = tr.start_sample
    eng = engine(paths)
    assert eng.shake_end("early", bar.sample_ns(first + 120)) == []
    (res,) = eng.add_block(msg)
    assert res.status == (f"window starts before the oldest buffered bending sample (needs index "
                          f"{first + 120}, oldest buffered {first + 190_000}; buffer_s=10): its "
                          "samples were overwritten by newer ones"), res.status
    assert res.label == "" and len(res.output) == 0
    assert res.stamp_ns == bar.sample_ns(first + 3119)    # the window's own last sample

    (late,) = eng.shake_end("late", bar.sample_ns(first + 195_000))   # inside the kept tail
    expected = readouts["summary"].predict_one(
        Trial(samples[195_000:198_000], 1000.0, bar.channels, sensing="bending"))
    assert late.status == "ok", late.status
    np.testing.assert_array_equal(late.output, expected)
    assert late.stamp_ns == bar.sample_ns(first + 197_999)


def test_no_readout_and_failed_start_up_load(bar, models, held_out, tmp_path):
    tr = held_out[0]
    eng = InferenceEngine()
    (res,) = eng.event(bar.event(tr, SHAKE_END, "n"))
    assert res.status == NO_READOUT
    missing = tmp_path / "nope.npz"
    with pytest.raises(ModelFileError) as err:
        eng.load(str(missing))
    eng.set_load_failure(str(err.value))
    (res,) = eng.event(bar.event(tr, SHAKE_END, "m"))
    assert res.status == f"no readout loaded: {err.value}" and "nope.npz" in res.status


def test_unknown_candidate_refuses_the_model(models):
    paths, _ = models
    with pytest.raises(S2LError, match="'\\+7' is not defined"):
        engine(paths, candidates=("-3", "+7"))


def test_window_parameter_must_match_the_training_length(models):
    paths, _ = models
    with pytest.raises(S2LError, match="trained on \\[3000\\]"):
        engine(paths, window_s=2.0)


def test_fused_bending_and_camera_matches_the_core(bar, models, held_out):
    paths, readouts = models
    tr = held_out[1]
    eng = engine(paths, "fused")
    assert eng.active.sensing == "bending+camera"
    eng.event(bar.event(tr, SHAKE_END, "f"))
    # the camera completes first here; the estimate waits for the gauges too
    assert feed(eng, bar.frames(tr)) == []
    (res,) = feed(eng, bar.blocks(tr))
    expected = readouts["fused"].predict_one((bending_trial(bar, tr), camera_trial(bar, tr)))
    np.testing.assert_array_equal(res.output, expected)
    assert res.status == "ok" and res.label == "+3" and res.sensing == "bending+camera"


def test_invisible_marker_in_the_window(bar, models, held_out):
    paths, _ = models
    tr = held_out[0]
    eng = engine(paths, "fused")
    eng.event(bar.event(tr, SHAKE_END, "v"))
    in_window = int(np.flatnonzero(tr.window_frames())[5])
    feed(eng, bar.frames(tr, hide={in_window: 7, in_window + 1: 7}))
    (res,) = feed(eng, bar.blocks(tr))
    assert res.status == "markers not visible in window: m07 (2/90 frames)"


def test_marker_channel_names_follow_xy_order():
    assert marker_channel_names(["m00", "m01"]) == ["m00_x", "m00_y", "m01_x", "m01_y"]


def test_ring_index_lookup_and_wraparound():
    ring = SampleRing("bending", capacity_s=0.1)  # 100 samples at 1 kHz
    ns = 1_000_000
    for b in range(0, 300, 20):
        if b == 120:
            continue  # lost block
        ring.prepare(b, ["a"], 1000.0)
        ring.add(b, b * ns, np.full((20, 1), b, np.float32), 20)
    assert ring.index_at_or_after(285 * ns) == 285
    assert ring.index_at_or_after(285 * ns + 100) == 285    # within the 1 us stamp tolerance
    assert ring.index_at_or_after(285 * ns + 2000) == 286
    assert ring.index_at_or_after(125 * ns) == 125      # inside the lost block: a gap
    assert ring.index_at_or_after(300 * ns) == 300      # the next sample to come
    assert ring.index_at_or_after(301 * ns) is None     # not known yet
    assert ring.oldest == 200 and ring.gaps == 1 and ring.samples_lost == 20
    data, state = ring.window(270, 30)
    assert (data[:, 0] == np.repeat([260, 280], [10, 20])).all() and (state == 1).all()
    assert ring.time_of(299) == 299 * ns
    ring.prepare(0, ["a"], 1000.0)  # index back to 0: a restarted source
    assert ring.empty and ring.resets == 1


def test_ring_block_longer_than_the_ring_keeps_its_times():
    """Only the newest `capacity` samples of a longer block are stored, each at its own time."""
    ring = SampleRing("bending", capacity_s=0.1)  # 100 samples at 1 kHz
    ns = 1_000_000
    ring.prepare(1000, ["a"], 1000.0)
    ring.add(1000, 5 * ns, np.arange(1000, 1300, dtype=np.float32)[:, None], 300)
    assert ring.oldest == 1200 and ring.next_index == 1300 and ring.first_index == 1000
    assert ring.index_at_or_after(5 * ns + 250 * ns) == 1250       # sample 250 of the block
    assert ring.index_at_or_after(5 * ns + 50 * ns) == 1050        # received, no longer held
    assert ring.time_of(1250) == 5 * ns + 250 * ns and ring.time_of(1050) == 5 * ns + 50 * ns
    data, state = ring.window(1200, 100)
    assert (data[:, 0] == np.arange(1200, 1300)).all() and (state == 1).all()
    ring.add(1300, 5 * ns + 300 * ns, np.full((20, 1), -1, np.float32), 20)
    assert ring.index_at_or_after(5 * ns + 310 * ns) == 1310 and ring.oldest == 1220


def test_cut_window_refuses_samples_it_does_not_hold():
    """Overwritten samples (received, then pushed out) and samples not received yet are named,
    never copied out of the ring positions they would occupy."""
    from s2l_inference.windows import cut_window

    ring = SampleRing("bending", capacity_s=0.1)
    ns = 1_000_000
    for b in range(0, 300, 20):
        ring.prepare(b, ["a"], 1000.0)
        ring.add(b, b * ns, np.full((20, 1), 1.0, np.float32), 20)
    old = cut_window(ring, 150, 60, buffer_note="buffer_s=0.1")
    assert [p.kind for p in old.problems] == ["before_buffer"] and old.data is None
    assert old.status == ("window starts before the oldest buffered bending sample (needs index 150, "
                          "oldest buffered 200; buffer_s=0.1): its samples were overwritten by newer ones")
    ahead = cut_window(ring, 260, 60)
    assert [p.kind for p in ahead.problems] == ["incomplete"] and ahead.data is None
    assert ahead.status == "window not complete: needs bending samples up to index 319, newest is 299"
    late = SampleRing("bending", capacity_s=0.1)
    late.prepare(500, ["a"], 1000.0)
    late.add(500, 500 * ns, np.full((20, 1), 1.0, np.float32), 20)
    assert cut_window(late, 490, 20).status == ("window starts before the oldest buffered bending "
                                                "sample (needs index 490, oldest buffered 500)")


def test_an_index_jump_counts_as_a_jump_not_as_lost_samples():
    """A counter that jumps by 2**62 while 20 ms pass reported samples_lost = 4.6e18; the
    stamps say how many samples can have been lost, so it is one index jump instead."""
    ring = SampleRing("bending", capacity_s=0.1)
    ns = 1_000_000
    block = np.ones((20, 1), np.float32)

    def add(first, t_ms):
        ring.prepare(first, ["a"], 1000.0)
        ring.add(first, t_ms * ns, block, 20)

    for b in range(0, 100, 20):
        add(b, b)
    add(120, 120)                      # block 100 lost: 20 samples in 20 ms
    assert (ring.gaps, ring.samples_lost, ring.index_jumps) == (1, 20, 0)
    jump = 2**62
    add(jump + 140, 140)               # the counter jumps, the clock does not
    assert (ring.gaps, ring.samples_lost) == (2, 20)
    assert ring.index_jumps == 1
    add(jump + 160, 160)               # and goes on from there: no gap
    assert (ring.gaps, ring.samples_lost, ring.index_jumps) == (2, 20, 1)
    day = 10**8                        # ~28 h of samples, and the stamps agree (they can be off too):
    add(jump + 180 + day, 180 + day)   # more than an hour at once is a jump whatever they say
    assert (ring.gaps, ring.samples_lost, ring.index_jumps) == (3, 20, 2)
    add(jump + 200 + day + 1000, 200 + day + 1000)   # a 1 s stall, as the stamps say: lost
    assert (ring.gaps, ring.samples_lost, ring.index_jumps) == (4, 1020, 2)


def test_windows_of_a_dead_stream_are_answered_not_kept_forever(bar, models, held_out):
    from s2l_inference.engine import MAX_OPEN_WINDOWS

    paths, _ = models
    eng = engine(paths)
    tr = held_out[0]
    out = []
    for i in range(MAX_OPEN_WINDOWS + 2):  # SHAKE_ENDs, but no sensor data at all
        out += eng.event(bar.event(tr, SHAKE_END, f"t{i}"))
    assert [r.trial_id for r in out] == ["t0", "t1"] and len(eng.open) == MAX_OPEN_WINDOWS
    assert out[0].status.startswith("window never completed") and "bending stream" in out[0].status


def test_a_restarted_node_does_not_answer_the_latched_history_again(bar, models, held_out):
    """A node started late gets old trials' SHAKE_END / ABORTED from trial/events' latched
    history: windows wholly before its first sample are closed without an answer (the node
    that ran then answered them), a window its stream reaches into is answered with the reason."""
    paths, _ = models
    old, cut, live = held_out[0], held_out[1], held_out[2]
    eng = engine(paths)
    assert eng.event(bar.event(old, SHAKE_END, "old")) == []     # history, before any sample
    assert eng.event(bar.event(old, ABORTED, "old-aborted", detail="x")) == []
    eng.event(bar.event(old, SHAKE_END, "aborted-later"))
    assert eng.event(bar.event(old, ABORTED, "aborted-later", detail="servo bus lost")) == []
    eng.event(bar.event(cut, SHAKE_END, "cut"))
    blocks = list(bar.blocks(cut))
    k = window_start_block(cut) + 50          # the node's stream begins 1 s into cut's window
    results = feed(eng, blocks[k:])
    assert [r.trial_id for r in results] == ["cut"]
    assert results[0].status.startswith("window starts before the oldest buffered bending sample")
    assert eng.counters.trials_before_start == 2 and not eng.open
    eng.event(bar.event(live, SHAKE_END, "live"))             # from now on, as always
    (res,) = feed(eng, bar.blocks(live))
    assert res.trial_id == "live" and res.status == "ok"
    (again,) = eng.event(bar.event(live, SHAKE_END, "again"))  # a window inside the stream it saw
    assert again.status == "ok" and eng.counters.trials_before_start == 2


def _estimate(eng, streams, tr, trial_id):
    eng.event(streams.event(tr, SHAKE_END, trial_id))
    return [r for r in feed(eng, streams.blocks(tr)) if r.trial_id == trial_id]


def test_a_calibrated_readout_answers_with_its_confidence(bar, models, held_out):
    paths, readouts = models
    eng = engine(paths, "calibrated")
    tr = held_out[0]
    (res,) = _estimate(eng, bar, tr, "t1")
    ro = readouts["calibrated"]
    a = ro.assess(bending_trial(bar, tr), res.target_distances, res.target_labels)
    assert res.ok and res.label == "-3"
    assert (res.confidence, res.prediction_level, res.prediction_set) == (a.confidence, 0.8, a.prediction_set)
    assert res.ood_score == pytest.approx(a.ood_score) and res.ood_score <= res.ood_threshold
    assert res.window_s == 3.0 and not res.provisional
    plain = engine(paths, "summary")                  # no calibration: NaN, nothing flagged
    (res,) = _estimate(plain, bar, tr, "t2")
    assert res.ok and math.isnan(res.confidence) and res.prediction_set == () and math.isnan(res.ood_score)


@pytest.mark.parametrize("reject", [True, False])
def test_a_window_unlike_the_training_windows_is_rejected_or_flagged(bar, models, empty_bar, reject):
    """No payload in the bar: the readout would still name a cell; the OOD flag says it is a guess."""
    paths, _ = models
    eng = engine(paths, "calibrated", reject_ood=reject)
    (res,) = _estimate(eng, empty_bar, empty_bar.trials[0], "empty")
    assert res.ood_score > res.ood_threshold and len(res.output) == 2
    if reject:
        assert res.status.startswith("ood: score ") and "unlike the readout's training windows" in res.status
        assert res.label == "" and eng.counters.trials_failed == 1
    else:
        assert res.ok and res.label in ("-3", "+3")


def _ladder_engine(paths, **kw):
    eng = InferenceEngine(candidates=("-3", "+3"), **kw)
    eng.load(str(paths["calibrated"]), anytime=[str(paths["rung2"]), str(paths["rung1"])])
    return eng


def test_anytime_publishes_provisional_estimates_and_decides_early(bar, models, held_out):
    paths, readouts = models
    tr = held_out[0]
    eng = _ladder_engine(paths, anytime_confidence=0.0, anytime_agree=2)   # two agreeing windows decide
    assert [r.window_s for r in eng.active.rungs] == [1.0, 2.0]
    res = _estimate(eng, bar, tr, "t1")
    assert [(r.window_s, r.provisional) for r in res] == [(1.0, True), (2.0, False)]   # decided at 2 s
    assert res[0].label == res[1].label == "-3" and eng.counters.trials_estimated == 1
    expected = readouts["rung1"].predict_one(bending_trial(bar, tr, n=1000))
    np.testing.assert_array_equal(res[0].output, expected)          # a rung is its own readout
    assert res[1].stamp_ns < bar.sample_ns(tr.start_sample + tr.window_start_step + 2999)   # before 3 s
    assert "t1" not in eng.open


def test_anytime_goes_to_the_full_window_when_no_rung_is_confident(bar, models, held_out):
    paths, _ = models
    eng = _ladder_engine(paths, anytime_confidence=1.01)     # never reached
    res = _estimate(eng, bar, held_out[1], "t2")
    assert [(r.window_s, r.provisional) for r in res] == [(1.0, True), (2.0, True), (3.0, False)]
    assert eng.counters.trials_estimated == 1 and eng.counters.trials_failed == 0


def test_a_ladder_that_does_not_fit_the_readout_is_refused(models):
    paths, _ = models
    eng = InferenceEngine(candidates=("-3", "+3"))
    with pytest.raises(S2LError, match="window 2 s, not shorter than the main 1 s"):
        eng.load(str(paths["rung1"]), anytime=[str(paths["rung2"])])
    assert eng.active is None


# ------------------------------------------------------------------------------ online update (issue 15)
def _labelled(streams, tr, trial_id):
    ev = streams.event(tr, SHAKE_END, trial_id)
    ev.label = str(tr.spec.label)
    return ev


def test_online_update_adds_labelled_trials_exactly_after_their_estimate(bar, models, held_out):
    """A labelled trial (CollectTrials) is decoded by the readout as it was, then added to it
    (Readout.update: the same weights as the update done offline on the same window); an
    unlabelled trial is not added; a window opened before the update keeps its readout."""
    paths, readouts = models
    eng = engine(paths, online_update=True)
    first = eng.active
    a, b, c = held_out[:3]
    eng.event(_labelled(bar, a, "collect-1"))
    eng.event(bar.event(b, SHAKE_END, "plain"))          # unlabelled, its window open across the update
    (ra,) = feed(eng, bar.blocks(a))
    assert ra.status == "ok" and ra.model_id == first.model_id          # decoded before the update
    (trial_id, updated), = eng.updates
    assert trial_id == "collect-1" and eng.active is updated and updated.model_id == first.model_id + "+u1"
    offline = readouts["summary"].update_labels([bending_trial(bar, a)], trial_ids=["collect-1"])
    np.testing.assert_allclose(updated.readout.coef_, offline.coef_, rtol=0, atol=1e-12)
    assert updated.readout.lineage[0]["added_trial_ids"] == ["collect-1"]
    (rb,) = feed(eng, bar.blocks(b))
    assert rb.model_id == first.model_id and len(eng.updates) == 1    # opened before: the old readout
    eng.event(_labelled(bar, c, "collect-2"))
    (rc,) = feed(eng, bar.blocks(c))
    assert rc.model_id == first.model_id + "+u1"
    np.testing.assert_allclose(rc.output, offline.predict_one(bending_trial(bar, c)), rtol=0, atol=1e-9)
    assert eng.active.model_id == first.model_id + "+u2" and len(eng.active.readout.train_trial_ids) == 10


def test_online_update_skips_what_it_cannot_add(bar, models, held_out):
    paths, _ = models
    warnings = []
    eng = engine(paths, online_update=True, warn=warnings.append)
    tr = held_out[0]
    ev = _labelled(bar, tr, "bad-label")
    ev.label = "coor2"                                   # not a bar label
    eng.event(ev)
    feed(eng, bar.blocks(tr))
    assert eng.updates == [] and any("not added to the readout" in w and "coor2" in w for w in warnings)
    gappy = held_out[1]
    k = window_start_block(gappy) + 10
    eng.event(_labelled(bar, gappy, "with-gap"))
    feed(eng, bar.blocks(gappy, skip={k}))
    assert eng.updates == [] and any("with-gap" in w and "gap" in w for w in warnings)
    off = engine(paths)                                  # the default: no update
    off.event(_labelled(bar, held_out[2], "labelled"))
    feed(off, bar.blocks(held_out[2]))
    assert off.updates == [] and off.active.readout.lineage == []

"""One block stream, two paths: the live inference engine (fed the bag's messages in log order, as
the node is fed them over DDS) and the offline extraction (load_trials on the same bag) cut every
window bit for bit the same, and a faulty window gets the same verdict both ways - they share one
window cutter (s2l_inference.windows), so training and serving cannot drift apart."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from s2l_common import bags
from s2l_common.bags.reading import raw_messages, read_messages
from s2l_common.contract import SHAKE_END, stamp_to_ns
from s2l_inference.core import Readout
from s2l_inference.engine import InferenceEngine
from s2l_inference.offline.bag_trials import load_trials
from s2l_inference.offline.errors import BadWindowError, TrialGapError

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
BENDING, EVENTS = "/s2l/bending/raw", "/s2l/trial/events"


def live_results(bag: Path, readout: Path, candidates=()) -> dict:
    """trial id -> WindowResult of an engine fed the bag's blocks and events in log order."""
    eng = InferenceEngine(candidates=candidates)
    eng.load(str(readout))
    out = {}
    for topic, _type, _t, msg in read_messages(bag, [BENDING, EVENTS]):
        results = eng.add_block(msg) if topic == BENDING else eng.event(msg)
        out.update({r.trial_id: r for r in results})
    assert not eng.open, "windows left open at the end of the bag"
    return out


def assert_same_windows(live: dict, offline) -> int:
    """Every offline trial's window equals the live window of that trial, bit for bit."""
    for trial in offline.trials:
        res = live[trial.trial_id]
        assert res.ok, res.status
        (w,) = res.windows
        assert w.start == trial.meta["first_counter"] and w.data.shape == trial.data.shape
        # float32 -> float64 is exact and one-to-one: equal bytes means equal float32 samples
        assert w.data.astype(np.float64).tobytes() == trial.data.tobytes()
        assert tuple(w.channels) == trial.channels and w.rate == trial.sample_rate
    return len(offline.trials)


def test_recorded_fixture_bags_cut_the_same_windows_live_and_offline():
    """The committed bags (recorded by the live graph) through the readout used live."""
    readout = FIXTURES / "live_readout.npz"
    ro = Readout.load(readout)
    for name in ("bar60_m3", "bar60_p3"):
        bag = FIXTURES / "bags" / name
        live = live_results(bag, readout, ("-3", "+3"))
        offline = load_trials([bag], "bending", ro.window.window_s, ro.window.delay_s)
        assert assert_same_windows(live, offline) == len(live) == 2
        for trial in offline.trials:    # the same input gives the same output, exactly
            np.testing.assert_array_equal(live[trial.trial_id].output, ro.predict_one(trial))


def window_blocks(bag: Path) -> list[list[int]]:
    """Per trial (in order), the first_sample_index of the blocks inside its 3 s window."""
    blocks = [m for _, _, _, m in read_messages(bag, [BENDING])]
    epoch = stamp_to_ns(blocks[0].header.stamp) - int(blocks[0].first_sample_index) * 1_000_000
    ends = [stamp_to_ns(m.header.stamp) for _, _, _, m in read_messages(bag, [EVENTS]) if m.kind == SHAKE_END]
    return [[int(b.first_sample_index) for b in blocks
             if (t - epoch) // 1_000_000 + 100 <= b.first_sample_index < (t - epoch) // 1_000_000 + 2900]
            for t in ends]


def write_faulty_copy(src: Path, dst: Path, faults: dict[int, str]) -> None:
    """A copy of ``src`` with one fault per listed block (first_sample_index -> fault)."""
    with bags.BagWriter(dst) as w:
        for topic, t, raw in raw_messages(src):
            if topic == BENDING:
                msg = bags.deserialize(raw, "s2l_msgs/msg/SensorBlock")
                fault = faults.get(int(msg.first_sample_index))
                if fault == "gap":
                    continue                                # lost by the DAQ
                if fault in ("nan", "saturated"):
                    data = np.array(msg.data, np.float32)
                    data[7] = np.nan if fault == "nan" else 9.9997
                    msg.data = data
                elif fault == "malformed":
                    msg.num_samples = int(msg.num_samples) + 1   # the header no longer fits the data
                raw = bags.serialize(msg, "s2l_msgs/msg/SensorBlock")
            w.write_raw(topic, raw, t)


@pytest.fixture(scope="module")
def bar_readout(bar_bag, tmp_path_factory):
    """A summary readout trained offline on the clean simulated bag (what s2l-train would save)."""
    ex = load_trials([bar_bag[0]], "bending", 3.0)
    path = tmp_path_factory.mktemp("readout") / "bar.npz"
    Readout("summary").fit_labels(ex.trials, ex.labels, "bar", window=ex.window).save(path)
    return path


def test_simulated_bag_with_faults_same_windows_and_same_verdicts(bar_bag, bar_readout, tmp_path):
    clean, _specs = bar_bag
    blocks = window_blocks(clean)
    faults = {blocks[1][40]: "gap", blocks[2][10]: "nan", blocks[4][55]: "saturated",
              blocks[5][20]: "malformed"}
    bag = tmp_path / "faulty"
    write_faulty_copy(clean, bag, faults)

    live = live_results(bag, bar_readout)
    offline = load_trials([bag], "bending", 3.0, skip_bad=True)
    ids = list(live)
    assert len(ids) == 9 and offline.trial_ids == [ids[k] for k in (0, 3, 6, 7, 8)]
    assert assert_same_windows(live, offline) == 5

    verdicts = {s["trial_id"]: s["reason"] for s in offline.skipped}
    expected = {1: "gap: 20 samples lost at index ", 2: "nan in window: bending block at index ",
                4: "saturated: ", 5: "gap: 20 samples lost at index "}
    for k, start in expected.items():
        status = live[ids[k]].status
        assert status.startswith(start), status
        assert status in verdicts[ids[k]], (status, verdicts[ids[k]])   # the live text, verbatim
    assert "; malformed input: bending block at index" in live[ids[5]].status
    # without skip_bad the first faulty trial stops the extraction, with its kind of error
    with pytest.raises(TrialGapError, match=live[ids[1]].status):
        load_trials([bag], "bending", 3.0)
    nan_only = tmp_path / "nan_only"
    write_faulty_copy(clean, nan_only, {blocks[2][10]: "nan"})
    with pytest.raises(BadWindowError, match=r"nan in window: bending block at index \d+ \(20 samples\) "
                                             r"dropped: 1 non-finite values"):
        load_trials([nan_only], "bending", 3.0)

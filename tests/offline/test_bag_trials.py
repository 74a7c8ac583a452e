"""Bag -> trials: counts, labels, exact windows, label overrides and every error of the issue."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from s2l_drivers.sim.batch import BatchSimulator
from s2l_inference.core import WindowError, window_trials
from s2l_inference.offline.bag_trials import load_trials
from s2l_inference.offline.errors import (
    BagContentError,
    ChannelMismatchError,
    LabelFileError,
    TrialGapError,
    UnlabelledTrialError,
)
from s2l_inference.offline.label_files import read_label_file
from synthetic_bags import SEED, synthetic_trials, write_synthetic_bag


def test_sim_bag_trials_equal_the_simulators_own_windows(cross_bag, bend_params):
    path, specs = cross_bag
    ex = load_trials([path], "bending", 3.0)
    assert len(ex.trials) == len(specs) == 12
    assert ex.labels == [s.label for s in specs]
    meta = yaml.safe_load((path / "sim_params.yaml").read_text())
    assert ex.trial_ids == [t["trial_id"] for t in meta["trials"]]
    assert all(t.data.shape == (3000, 12) for t in ex.trials)
    assert {r["payload_mass_g"] for r in ex.records} == {100.0}
    assert ex.containers() == ["cross"]
    # the bag path gives exactly the samples the simulator put in its readout window
    with BatchSimulator(bend_params, "cross") as sim:
        ref = sim.simulate(specs, seed=SEED)
    for tr, rd in zip(ex.trials, ref):
        np.testing.assert_array_equal(tr.data, rd.window_gauges().astype(np.float64))
    cam = load_trials([path], "camera", 3.0)
    assert cam.trials[0].sample_rate == 30.0
    for tr, rd in zip(cam.trials, ref):
        assert tr.data.shape == (90, 38)
        np.testing.assert_array_equal(tr.data, rd.window_markers().astype(np.float64))


def test_window_length_delay_and_fused_streams(cross_bag):
    path, _ = cross_bag
    ex = load_trials([path], "bending", 2.5, delay_s=0.1)
    assert all(t.data.shape == (2500, 12) for t in ex.trials)
    full = load_trials([path], "bending", 3.0)
    np.testing.assert_array_equal(ex.trials[0].data, full.trials[0].data[100:2600])
    both = load_trials([path], "both", 3.0)
    cam, bend = both.trials[0]
    assert (cam.sensing, cam.data.shape, bend.sensing, bend.data.shape) == ("camera", (90, 38), "bending", (3000, 12))
    # whole ringdown (window_s=None) windows like the direct cut
    whole = load_trials([path], "bending", None)
    assert whole.trials[0].n_frames == 3000
    np.testing.assert_array_equal(window_trials(whole.trials, 2.0)[3].data, full.trials[3].data[:2000])


def test_label_override_csv_and_yaml(cross_bag, tmp_path):
    path, specs = cross_bag
    ids = load_trials([path], "bending").trial_ids
    csv_file = tmp_path / "labels.csv"
    csv_file.write_text(f"trial_id,label,payload_mass_g\n{ids[0]},coor3,\n{ids[1]},coor4,40\n")
    ex = load_trials([path], "bending", label_file=csv_file)
    assert ex.labels[:3] == ["coor3", "coor4", specs[2].label]
    assert [r["label_source"] for r in ex.records[:3]] == ["file", "file", "events"]
    assert ex.records[1]["payload_mass_g"] == 40.0
    y = tmp_path / "labels.yaml"
    y.write_text(yaml.safe_dump({ids[2]: "coor1", ids[3]: {"label": "coor2", "container": "cross"}}))
    ex = load_trials([path], "bending", label_file=y)
    assert ex.labels[2:4] == ["coor1", "coor2"]
    y.write_text(yaml.safe_dump({"trials": [{"trial_id": ids[5], "label": "coor1"}]}))
    assert load_trials([path], "bending", label_file=y).labels[5] == "coor1"
    # masses from the override select trials
    csv_file.write_text(f"trial_id,label,payload_mass_g\n{ids[1]},coor4,40\n")
    assert load_trials([path], "bending", label_file=csv_file, masses_g=[40]).trial_ids == [ids[1]]


def test_bad_label_files_are_named(cross_bag, tmp_path):
    path, _ = cross_bag
    bad = tmp_path / "bad.csv"
    bad.write_text("id,class\nx,coor1\n")
    with pytest.raises(LabelFileError, match="trial_id,label"):
        read_label_file(bad)
    bad.write_text("trial_id,label\nnope-0001,coor1\n")
    with pytest.raises(LabelFileError, match="not in the bags.*nope-0001"):
        load_trials([path], "bending", label_file=bad)
    dup = tmp_path / "dup.yaml"
    dup.write_text("- {trial_id: a, label: coor1}\n- {trial_id: a, label: coor2}\n")
    with pytest.raises(LabelFileError, match="appears twice"):
        read_label_file(dup)
    with pytest.raises(LabelFileError, match="does not exist"):
        read_label_file(tmp_path / "missing.csv")


def test_bag_without_the_needed_topics(tmp_path, bar_bag):
    p = tmp_path / "events_only"
    write_synthetic_bag(p, synthetic_trials(2), with_gauges=False)
    with pytest.raises(BagContentError, match=r"no messages on /s2l/bending/raw.*--sensing"):
        load_trials([p], "bending")
    with pytest.raises(BagContentError, match="/s2l/camera/markers"):
        load_trials([bar_bag[0]], "camera")
    with pytest.raises(BagContentError, match="does not exist"):
        load_trials([tmp_path / "nothing"], "bending")


def test_unlabelled_trials(tmp_path):
    trials = synthetic_trials(2)
    trials[3]["label"] = ""
    p = tmp_path / "unlabelled"
    write_synthetic_bag(p, trials)
    with pytest.raises(UnlabelledTrialError, match=r"1 trial\(s\) have no label.*T-003.*--labels"):
        load_trials([p], "bending")
    f = tmp_path / "fix.csv"
    f.write_text("trial_id,label\nT-003,coor4\n")
    ex = load_trials([p], "bending", label_file=f)
    assert ex.labels[3] == "coor4" and ex.records[3]["label_source"] == "file"


def test_trial_shorter_than_the_window(tmp_path):
    trials = synthetic_trials(2)
    trials[2]["ringdown_s"] = 2.0      # the sequencer ended this trial's window after 2 s
    p = tmp_path / "short"
    write_synthetic_bag(p, trials)
    with pytest.raises(WindowError, match=r"trial T-002 .*3000 samples.*only 2000.*--window <= 2.000"):
        load_trials([p], "bending", 3.0)
    assert len(load_trials([p], "bending", 2.0).trials) == 8
    ex = load_trials([p], "bending", 3.0, skip_bad=True)
    assert len(ex.trials) == 7 and ex.skipped[0]["trial_id"] == "T-002"


def test_gap_inside_a_window_names_the_trial(tmp_path):
    p = tmp_path / "gap"
    # trial 1: SHAKE_END at 4.3 s -> window samples 4300..7299; block 250 = samples 5000..5019
    write_synthetic_bag(p, synthetic_trials(2), drop_blocks=(250,))
    with pytest.raises(TrialGapError, match=r"trial T-001 .*gap: 20 samples lost at index 5000; the first "
                                            r"0\.700 s into it"):
        load_trials([p], "bending", 3.0)
    ex = load_trials([p], "bending", 3.0, skip_bad=True)
    assert [s["trial_id"] for s in ex.skipped] == ["T-001"] and len(ex.trials) == 7
    # a gap outside every window (between trials) is harmless: block 170 = 3.40..3.42 s
    q = tmp_path / "gap_between"
    write_synthetic_bag(q, synthetic_trials(2), drop_blocks=(170,))
    assert len(load_trials([q], "bending", 3.0).trials) == 8


def test_channel_sets_that_differ_between_bags(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    write_synthetic_bag(a, synthetic_trials(2))
    write_synthetic_bag(b, synthetic_trials(2), channels=["g0", "g2", "g1"])
    with pytest.raises(ChannelMismatchError, match=r"bag .*b differ from those of bag .*a.*different order"):
        load_trials([a, b], "bending")
    c = tmp_path / "c"
    write_synthetic_bag(c, synthetic_trials(2), fs=500.0)
    with pytest.raises(ChannelMismatchError, match="500 Hz"):
        load_trials([a, c], "bending", 2.0)


def test_aborted_skipped_and_shared_ids_qualified(tmp_path):
    trials = synthetic_trials(2)
    trials[1]["aborted"] = True
    a, b = tmp_path / "day1", tmp_path / "day2"
    write_synthetic_bag(a, trials)
    write_synthetic_bag(b, synthetic_trials(2))
    ex = load_trials([a, b], "bending")
    assert len(ex.trials) == 15
    assert ex.skipped == [{"trial_id": "day1:T-001", "bag": str(a), "reason": "ABORTED (operator stop)"}]
    assert ex.trial_ids[0] == "day1:T-000" and ex.trial_ids[7] == "day2:T-000"
    f = tmp_path / "l.yaml"
    f.write_text("T-002: coor1\n")
    with pytest.raises(LabelFileError, match="ambiguous.*day1:T-002"):
        load_trials([a, b], "bending", label_file=f)
    f.write_text("'day2:T-002': coor1\n")
    assert load_trials([a, b], "bending", label_file=f).labels[9] == "coor1"

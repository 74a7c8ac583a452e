"""s2l-train end to end: the installed executable as a subprocess on real bags."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from s2l_common.bags.digest import sha256_file
from s2l_inference.core import Readout, balanced_loo, train_test_by_label
from s2l_inference.offline.bag_trials import load_trials


def s2l_train() -> str:
    """The executable where `ros2 run s2l_inference s2l-train` finds it (else on PATH)."""
    try:
        from ament_index_python.packages import get_package_prefix

        exe = Path(get_package_prefix("s2l_inference")) / "lib" / "s2l_inference" / "s2l-train"
        if exe.exists():
            return str(exe)
    except Exception:
        pass
    exe = shutil.which("s2l-train")
    assert exe, "s2l-train is not installed: run `make build` (tests run inside scripts/s2l-run)"
    return exe


def run(*args, cwd=None):
    return subprocess.run([s2l_train(), *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=120, env=dict(os.environ))


def test_train_cross_bag_end_to_end(cross_bag, tmp_path):
    path, specs = cross_bag
    model = tmp_path / "task1.npz"
    p = run(path, "--representation", "raw", "--model", model)
    assert p.returncode == 0, p.stderr
    assert "reading bags" in p.stderr and "12 trials from 1 bag(s)" in p.stderr  # progress
    rep = json.loads(model.with_suffix(".json").read_text())
    v = rep["validation"]
    # the report is the core's own protocol result on the same trials
    ex = load_trials([path], "bending", 3.0)
    ref = balanced_loo(ex.trials, None, "cross", representation="raw")
    assert v["protocol"] == "balanced_loo" and v["counts"] == ref.counts
    assert [r["predicted"] for r in v["trials"]] == list(ref.predicted)
    np.testing.assert_allclose([r["output"] for r in v["trials"]], ref.outputs, rtol=0, atol=1e-12)
    assert int(np.trace(np.array(v["confusion"]["matrix"]))) == ref.correct
    assert rep["bags"][0]["sha256"] and len(rep["bags"][0]["sha256"]) == 64
    assert rep["parameters"]["window_s"] == 3.0 and rep["trials"]["by_label"] == {
        "coor1": 3, "coor2": 3, "coor3": 3, "coor4": 3}
    ro = Readout.load(model, channels=rep["streams"]["bending"]["channels"], sample_rate=1000.0)
    assert ro.representation == "raw" and tuple(ro.n_frames) == (3000,) and len(ro.train_trial_ids) == 12
    # the saved model is fitted on all trials: it reproduces a fit done here
    direct = Readout("raw").fit_labels(ex.trials, None, "cross")
    np.testing.assert_allclose(ro.predict(ex.trials), direct.predict(ex.trials), atol=1e-12)
    # calibrated on the protocol's held-out outputs: one score per trial, ||ybar - c_true||
    from s2l_inference.core import cross_scheme
    want = np.sort(np.linalg.norm(ref.outputs - cross_scheme().targets_for(ref.labels), axis=1))
    np.testing.assert_allclose(ro.calibration.scores, want, rtol=0, atol=1e-12)
    assert ro.novelty.n == 12 and ro.metadata["calibration"]["protocol"] == "balanced_loo"
    cal = rep["calibration"]
    assert cal["level"] == 0.9 and cal["n_scores"] == 12 and "confidence: 90 % sets" in p.stderr
    assert cal["threshold"] == pytest.approx(ro.calibration.threshold())


def test_anytime_windows_write_a_calibrated_ladder_beside_the_model(bar_bag, tmp_path):
    path, _ = bar_bag
    model = tmp_path / "bar.npz"
    p = run(path, "--anytime-windows", "2", "1", "--model", model)
    assert p.returncode == 0, p.stderr
    rep = json.loads(model.with_suffix(".json").read_text())
    files = [tmp_path / "bar.anytime-1s.npz", tmp_path / "bar.anytime-2s.npz"]
    assert [r["window_s"] for r in rep["anytime"]] == [1.0, 2.0]
    assert [r["path"] for r in rep["anytime"]] == [str(f) for f in files]
    assert "anytime_readouts:=" in p.stderr
    for w, f in zip((1.0, 2.0), files):
        ro = Readout.load(f)
        assert ro.window.window_s == w and ro.calibration is not None and tuple(ro.n_frames) == (int(w * 1000),)
        assert sha256_file(f) == next(r["sha256"] for r in rep["anytime"] if r["window_s"] == w)
    p = run(path, "--anytime-windows", "3", "--model", tmp_path / "x.npz", "--no-progress")
    assert p.returncode == 2 and "not a window shorter than --window 3 s" in p.stderr
    assert not (tmp_path / "x.npz").exists() and not (tmp_path / "x.anytime-3s.npz").exists()


def test_train_test_protocol_on_two_bags(bar_bag, tmp_path):
    path, _ = bar_bag
    model = tmp_path / "t3.npz"
    report = tmp_path / "t3_report.json"
    p = run(path, "--protocol", "train-test", "--train-labels", "-3", "+3", "--test-labels", "+4",
            "--candidates", "-4", "-3", "-2", "+2", "+3", "+4", "--model", model, "--report", report,
            "--no-progress")
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""                                             # --no-progress
    rep = json.loads(report.read_text())
    v = rep["validation"]
    ex = load_trials([path], "bending")
    ref = train_test_by_label(ex.trials, None, "bar", ["-3", "+3"], ["+4"],
                              candidates=["-4", "-3", "-2", "+2", "+3", "+4"])
    assert v["counts"] == ref.counts and v["total"] == 3
    assert v["regression"]["+4"]["n"] == 3
    assert v["regression"]["+4"]["mean"] == pytest.approx(float(ref.outputs[:, 0].mean()), abs=1e-12)
    assert rep["model"]["n_training_trials"] == 6
    assert Readout.load(model).scheme.name == "bar"


def test_cli_errors_exit_2_with_the_fix(bar_bag, tmp_path):
    path, _ = bar_bag
    p = run(path, "--sensing", "camera", "--model", tmp_path / "m.npz")
    assert p.returncode == 2
    assert "s2l-train: error:" in p.stderr and "/s2l/camera/markers" in p.stderr
    assert "Traceback" not in p.stderr
    p = run(path, "--window", "3.5", "--model", tmp_path / "m.npz", "--no-progress")
    assert p.returncode == 2 and "--window <= 3.000" in p.stderr
    p = run(path, "--protocol", "train-test", "--model", tmp_path / "m.npz", "--no-progress")
    assert p.returncode == 2 and "--train-labels" in p.stderr
    p = run(path, "--model", tmp_path / "no" / "m.npz", "--no-progress")
    assert p.returncode == 2 and "does not exist" in p.stderr
    p = run(path, "--confidence-level", "90", "--model", tmp_path / "m.npz", "--no-progress")
    assert p.returncode == 2 and "--confidence-level must be a number in (0, 1)" in p.stderr
    assert not (tmp_path / "m.npz").exists()


def test_unwritable_outputs_are_refused_before_training_with_one_line(bar_bag, tmp_path):
    """--model naming a folder, --report naming a folder, a path where no file can be created
    (/proc), a path under a file: exit 2 with one error line before any bag is read, and neither
    output written (never a model without its report)."""
    path, _ = bar_bag
    out = tmp_path / "out"
    out.mkdir()
    folder = out / "a_folder"
    folder.mkdir()
    (folder / "kept").write_text("the user's")
    plain = out / "plain_file"
    plain.write_text("the user's")
    cases = [
        (["--model", folder], "--model " + str(folder) + " is a folder"),
        (["--model", out / "m.npz", "--report", folder], "--report " + str(folder) + " is a folder"),
        (["--model", out / "m.npz", "--report", "/proc/s2l.json"], "cannot write --report /proc/s2l.json"),
        (["--model", out / "m.npz", "--report", plain / "r.json"], f"{plain} is not a folder"),
        (["--model", out / "m.npz", "--report", out / "m.npz"], "are the same file"),
    ]
    for args, why in cases:
        p = run(path, *args)                       # with progress: it shows when bags are read
        assert p.returncode == 2, (args, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("s2l-train: error:") and why in lines[0], (args, p.stderr)
        assert sorted(x.name for x in out.iterdir()) == ["a_folder", "plain_file"], args  # nothing written
        assert (folder / "kept").read_text() == "the user's" and plain.read_text() == "the user's"
    p = run(path, "--model", out / "m.npz", "--no-progress")
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in out.iterdir()) == ["a_folder", "m.json", "m.npz", "plain_file"]  # no temporaries
    rep = json.loads((out / "m.json").read_text())
    assert rep["model"]["sha256"] == sha256_file(out / "m.npz")


def test_update_adds_new_bags_exactly_and_records_the_lineage(cross_bag, bend_params, tmp_path):
    """s2l-train --update: the model plus a second bag equals training on both bags (the stored
    moments are the refit's), the lineage names the parent and the trials, the parent is
    untouched; contradicting options and overwriting the parent are refused with the fix."""
    from s2l_drivers.sim.dataset import dataset_specs, generate_bag

    first, _ = cross_bag
    second = tmp_path / "week2"
    generate_bag(second, bend_params, dataset_specs(bend_params, "cross", [100], None, 1, seed=41), seed=41,
                 sensors=("gauges",))
    parent = tmp_path / "task1.npz"
    assert run(first, "--representation", "raw", "--ridge", "0.01", "--model", parent).returncode == 0
    digest = sha256_file(parent)
    p = run("--update", parent, second, "--no-progress")
    assert p.returncode == 0, p.stderr
    child = tmp_path / "task1.update1.npz"            # the default name, beside the parent
    assert "update 1 of" in p.stdout and f"model {child}" in p.stdout
    assert sha256_file(parent) == digest              # never overwritten
    both = tmp_path / "both.npz"
    assert run(first, second, "--representation", "raw", "--ridge", "0.01", "--model", both).returncode == 0
    up, ref = Readout.load(child), Readout.load(both)
    np.testing.assert_allclose(up.coef_, ref.coef_, rtol=0, atol=1e-9)
    # (training on both bags qualifies the ids both bags share with the bag's name)
    assert [t.split(":")[-1] for t in ref.train_trial_ids] == up.train_trial_ids and len(up.train_trial_ids) == 16
    (u,) = up.lineage
    assert u["parent_model_sha256"] == Readout.load(parent).metadata["model_sha256"] and len(u["added_trial_ids"]) == 4
    rep = json.loads(child.with_suffix(".json").read_text())
    assert rep["prequential"]["total"] == 4 and rep["parent"]["sha256"] == digest
    # a second update of the child (with forgetting) gets the next default name
    assert run("--update", child, second, "--forget", "0.5", "--no-progress").returncode == 0
    assert len(Readout.load(tmp_path / "task1.update2.npz").lineage) == 2
    # an update of the same parent again: a new name, the first update stays
    first_update = sha256_file(child)
    assert run("--update", parent, second, "--no-progress").returncode == 0
    assert sha256_file(child) == first_update and (tmp_path / "task1.update1-2.npz").is_file()
    for args, msg in ((("--update", parent, second, "--model", parent), "is the model being updated"),
                      (("--update", parent, second, "--model", tmp_path / ".." / tmp_path.name / "task1.npz"),
                       "is the model being updated"),
                      (("--update", parent, second, "--model", tmp_path / "n.npz", "--report", parent),
                       "is the model being updated"),
                      (("--update", parent, second, "--model", tmp_path / "n.npz", "--report", tmp_path / "n.npz"),
                       "are the same file"),
                      (("--update", parent, second, "--window", "2"), "differs from the model's"),
                      (("--update", parent, second, "--forget", "1.5"), "--forget must be in (0, 1]"),
                      (("--update", parent, second, "--ridge", "0.5"), "does not apply to --update"),
                      ((first, "--forget", "0.5", "--model", tmp_path / "x.npz"), "--forget applies to --update")):
        p = run(*args)
        assert p.returncode == 2 and msg in p.stderr and "Traceback" not in p.stderr, (args, p.stderr)
    assert sha256_file(parent) == digest


def test_sensing_both_trains_the_fused_readout_of_the_core(cross_bag, tmp_path):
    """--sensing both: gauges and markers of each trial fused (docs/readout.md, Fusion); the model
    has both streams and is the core's fused fit on the same trials."""
    path, _ = cross_bag
    model = tmp_path / "fused.npz"
    p = run(path, "--sensing", "both", "--representation", "summary", "--ridge", "0.1", "--model", model,
            "--no-progress")
    assert p.returncode == 0, p.stderr
    ro = Readout.load(model)
    assert sorted(s.sensing for s in ro.layout) == ["bending", "camera"] and ro.n_features == 8 * (12 + 38)
    ex = load_trials([path], "both", 3.0)
    direct = Readout("summary", ridge=0.1).fit_labels(ex.trials, None, "cross")
    np.testing.assert_allclose(ro.predict(ex.trials), direct.predict(ex.trials), rtol=0, atol=1e-9)

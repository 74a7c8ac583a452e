"""s2l-paper's two dataset sources give the same trials: bags written by generate_bag and cut by
load_trials, and the same simulation cut in memory (s2l_tasks/paper/datasets.py). Same windows to
the bit, same labels, ids, channels and rates, so the same readout outputs."""
from __future__ import annotations

import numpy as np
import pytest

from s2l_inference.core import balanced_loo, leave_one_out, train_test_by_label, window_sweep
from s2l_tasks.paper.datasets import Dataset, Generator


def _datasets(source):
    return [
        Dataset("s7_cam", "task1_camera_100g", 7, "camera", "cross", [100.0], None, 2, 7004, ["markers"],
                purpose="camera", source=source),
        Dataset("s7_train", "task3_train", 7, "bending", "bar", [60.0], ["-3", "+3"], 3, 7021, ["gauges"],
                purpose="train", source=source),
        Dataset("s7_test", "task3_test", 7, "bending", "bar", [60.0], ["+4"], 2, 7022, ["gauges"],
                purpose="test", source=source),
        Dataset("s7_long", "fig6b_bar", 7, "bending", "bar", [60.0], ["-2", "+2"], 2, 7041, ["gauges"],
                timing={"ringdown_s": 4.0, "window_s": 4.0}, purpose="long", source=source),
    ]


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    out = {}
    for source in ("bags", "memory"):
        root = tmp_path_factory.mktemp(source)
        gen = Generator(root / "work", root / "out", progress=False)
        ds = {d.name: gen.make(d) for d in _datasets(source)}
        out[source] = (gen, ds, root / "out")
    return out


def _load(both, source, names, sensing, window):
    gen, ds, _ = both[source]
    return gen.load([ds[n] for n in names], sensing, window)


@pytest.mark.parametrize("names, sensing, window", [
    (["s7_cam"], "camera", 3.0),
    (["s7_train", "s7_test"], "bending", 3.0),   # shared trial ids: qualified by the dataset name
    (["s7_long"], "bending", None),              # whole ringdown (window sweeps)
    (["s7_long"], "bending", 2.5),
])
def test_memory_trials_equal_bag_trials(both, names, sensing, window):
    a = _load(both, "bags", names, sensing, window)
    b = _load(both, "memory", names, sensing, window)
    assert len(a.trials) == len(b.trials) > 0
    assert a.labels == b.labels and a.trial_ids == b.trial_ids
    for x, y in zip(a.trials, b.trials):
        assert x.data.shape == y.data.shape and np.array_equal(x.data, y.data)
        assert (x.sample_rate, x.channels, x.sensing, x.container, x.payload_mass_g, x.label, x.window) == \
               (y.sample_rate, y.channels, y.sensing, y.container, y.payload_mass_g, y.label, y.window)
    if len(names) == 2:
        assert any(":" in t for t in a.trial_ids)


def test_memory_and_bag_give_the_same_readout_outputs(both):
    runs = []
    for source in ("bags", "memory"):
        cam = _load(both, source, ["s7_cam"], "camera", 3.0)
        bar = _load(both, source, ["s7_train", "s7_test"], "bending", 3.0)
        full = _load(both, source, ["s7_long"], "bending", None)
        res = [balanced_loo(cam.trials, None, "cross", representation="raw"),
               balanced_loo(cam.trials, None, "cross", representation="summary"),
               train_test_by_label(bar.trials, None, "bar", ["-3", "+3"], ["+4"], representation="summary"),
               train_test_by_label(bar.trials, None, "bar", ["-3", "+3"], ["+4"], representation="raw")]
        res += [r.result for r in window_sweep(full.trials, None, "bar", [1.0, 4.0], protocol=leave_one_out,
                                               representation="summary")]
        runs.append(res)
    for ra, rb in zip(*runs):
        assert ra.predicted == rb.predicted and ra.trial_ids == rb.trial_ids
        np.testing.assert_allclose(ra.outputs, rb.outputs, rtol=0, atol=1e-9)


def test_memory_datasets_write_the_bags_sim_params(both):
    for name in ("s7_cam", "s7_long"):
        a = (both["bags"][2] / "datasets" / f"{name}.yaml").read_text()
        b = (both["memory"][2] / "datasets" / f"{name}.yaml").read_text()
        assert a == b


def test_loading_mixed_sources_is_refused(both):
    from s2l_inference.core.errors import S2LConfigError

    gen, ds, _ = both["bags"]
    _, dm, _ = both["memory"]
    with pytest.raises(S2LConfigError, match="mix sources"):
        gen.load([ds["s7_train"], dm["s7_test"]], "bending", 3.0)

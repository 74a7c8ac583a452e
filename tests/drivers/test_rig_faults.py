"""rig_sim's fault injection without ROS (s2l_drivers.rig_faults): each request is taken up by the
loop at the sample it is about to simulate; a gap starts at the next block boundary and removes
exactly its samples (blocks split around it), a NaN burst hits exactly its samples and channels,
an unplug lasts its samples and cannot overlap another; bad requests say what is allowed."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from s2l_drivers.rig_faults import Fault, FaultError, FaultInjector, parse_channels

CHANNELS = ["a", "b", "c"]


def _request_in_thread(inj, *args, **kwargs):
    """A service call: request() from another thread, waiting for the loop."""
    out = {}

    def call():
        try:
            out["fault"] = inj.request(*args, **kwargs)
        except FaultError as exc:
            out["error"] = str(exc)
    t = threading.Thread(target=call)
    t.start()
    return t, out


def _take_up(inj, sample, next_block, *args, **kwargs):
    t, out = _request_in_thread(inj, *args, **kwargs)
    actions = []
    while t.is_alive():
        actions += inj.step(sample, next_block)
        t.join(0.001)
    return out, actions


def _blocks(inj, first, count, n=10):
    """Publish `count` blocks of n samples from `first` through the injector: (first, data) runs."""
    out = []
    for k in range(count):
        f = first + k * n
        data = np.arange(f, f + n, dtype=np.float32)[:, None].repeat(len(CHANNELS), axis=1)
        out += inj.apply(f, data)
    return out


def test_drop_samples_starts_at_the_next_block_and_leaves_an_exact_gap():
    inj = FaultInjector(CHANNELS, block_samples=10)
    out, actions = _take_up(inj, 105, 110, "drop_samples", 25)
    assert actions == [] and out["fault"] == Fault("drop_samples", 110, 135)
    runs = _blocks(inj, 100, 6)
    firsts = [f for f, _ in runs]
    assert firsts == [100, 135, 140, 150]                   # 110..134 never published
    assert [len(d) for _, d in runs] == [10, 5, 10, 10]     # the block with the gap's end: its tail
    assert runs[1][1][0, 0] == 135                           # sample 135's own values
    assert inj.counts["samples_dropped"] == 25
    assert _blocks(inj, 160, 1)[0][0] == 160                 # over: nothing is dropped any more


def test_a_gap_inside_a_block_splits_it():
    inj = FaultInjector(CHANNELS, block_samples=10)
    inj._active.append(Fault("drop_samples", 103, 106))
    runs = _blocks(inj, 100, 1)
    assert [(f, len(d)) for f, d in runs] == [(100, 3), (106, 4)]


def test_nan_burst_hits_exactly_its_samples_and_channels():
    inj = FaultInjector(CHANNELS, block_samples=10)
    out, _ = _take_up(inj, 104, 110, "nan_burst", 13, channels="c, a")
    assert out["fault"] == Fault("nan_burst", 104, 117, ("a", "c"))
    runs = _blocks(inj, 100, 3)
    data = np.concatenate([d for _, d in runs])
    bad = np.isnan(data)
    assert bad[:, 1].sum() == 0                              # channel b untouched
    rows = np.flatnonzero(bad[:, 0])
    np.testing.assert_array_equal(rows + 100, np.arange(104, 117))
    np.testing.assert_array_equal(bad[:, 0], bad[:, 2])
    assert inj.counts["nan_samples"] == 13
    # empty = every channel
    out, _ = _take_up(inj, 200, 200, "nan_burst", 1)
    assert out["fault"].channels == tuple(CHANNELS)


def test_unplug_lasts_its_samples_then_replugs_and_cannot_overlap():
    inj = FaultInjector(CHANNELS, block_samples=10)
    out, actions = _take_up(inj, 500, 500, "unplug_maestro", 2000)
    assert actions == ["unplug"] and out["fault"] == Fault("unplug_maestro", 500, 2500)
    assert inj.unplugged_until == 2500
    out, actions = _take_up(inj, 1000, 1000, "unplug_maestro", 10)
    assert "already unplugged until sample 2500" in out["error"] and actions == []
    assert inj.step(2499, 2500) == []
    assert inj.step(2500, 2500) == ["replug"] and inj.unplugged_until is None
    assert inj.counts["unplugs"] == 1 and [f.kind for f in inj.faults] == ["unplug_maestro"]


def test_describe_names_the_range_and_the_stamps():
    text = Fault("drop_samples", 10, 30).describe(epoch_ns=1_000_000_000, dt_ns=1_000_000)
    assert text.startswith("20 gauge samples dropped")
    fields = dict(kv.split("=") for kv in text.split("; ")[1].split())
    assert fields == {"kind": "drop_samples", "first_sample": "10", "end_sample": "30",
                      "start_ns": "1010000000", "end_ns": "1030000000"}


def test_bad_requests_say_what_is_allowed():
    inj = FaultInjector(CHANNELS, block_samples=10)
    with pytest.raises(FaultError, match="unknown fault 'melt'.*unplug_maestro, drop_samples, nan_burst"):
        inj.request("melt", 10)
    with pytest.raises(FaultError, match="at least 1 sample"):
        inj.request("drop_samples", 0)
    with pytest.raises(FaultError, match="x not a channel.*channels: a, b, c"):
        parse_channels("a,x", CHANNELS)
    with pytest.raises(FaultError, match="did not take the request up within"):
        inj.request("drop_samples", 5, timeout=0.05)     # no loop running


def test_a_request_given_up_on_is_never_injected_later():
    inj = FaultInjector(CHANNELS, block_samples=10)
    with pytest.raises(FaultError, match="did not take the request up"):
        inj.request("nan_burst", 5, timeout=0.01)
    assert inj.step(100, 100) == [] and inj.faults == []
    assert _blocks(inj, 100, 1)[0][1].sum() > 0 and not np.isnan(_blocks(inj, 110, 1)[0][1]).any()

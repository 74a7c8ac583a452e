"""Trials, windowing and multi-stream fusion."""

import numpy as np
import pytest

from s2l_inference.core import (
    Readout,
    S2LDataError,
    Trial,
    WindowError,
    WindowSpec,
    dynamic_summary,
    fuse_raw,
    window_trial,
)


def _ramp_trial(n=200, c=2, fs=100.0, **kw):
    data = np.arange(n * c, dtype=float).reshape(n, c)
    return Trial(data, fs, tuple(f"c{i}" for i in range(c)), **kw)


def test_trial_validation():
    with pytest.raises(S2LDataError, match="2 channel names for 3"):
        Trial(np.zeros((10, 3)), 100.0, ("a", "b"))
    with pytest.raises(S2LDataError, match="duplicate"):
        Trial(np.zeros((10, 2)), 100.0, ("a", "a"))
    with pytest.raises(S2LDataError, match="sample_rate"):
        Trial(np.zeros((10, 2)), 0.0)
    bad = np.zeros((10, 2))
    bad[3, 1] = np.nan
    with pytest.raises(S2LDataError, match=r"trial 'x7'.*frame 3, channel 'b'"):
        Trial(bad, 100.0, ("a", "b"), trial_id="x7")
    t = Trial(np.zeros((10, 2)), 50)
    assert t.channels == ("ch0", "ch1") and t.sample_rate == 50.0 and t.duration_s == pytest.approx(0.2)


def test_window_starts_at_shake_end_plus_delay():
    tr = _ramp_trial(shake_end_s=0.5, trial_id="a")
    w = window_trial(tr, window_s=1.0, delay_s=0.1)
    assert w.n_frames == 100
    np.testing.assert_array_equal(w.data, tr.data[60:160])
    assert w.window == WindowSpec(1.0, 0.1)
    assert w.shake_end_s == pytest.approx(-0.1)
    assert w.trial_id == "a" and w.channels == tr.channels


def test_window_too_long_is_an_error_not_a_truncation():
    tr = _ramp_trial(shake_end_s=0.5, trial_id="short")
    with pytest.raises(WindowError, match=r"'short'.*only 200 frames.*10 short"):
        window_trial(tr, window_s=1.5, delay_s=0.1)
    with pytest.raises(WindowError, match="before the first sample"):
        window_trial(tr, window_s=0.5, delay_s=-1.0)
    with pytest.raises(Exception, match="window_s"):
        window_trial(tr, window_s=0.0)


def test_fuse_equal_rates_is_concatenation():
    a = _ramp_trial(c=2, sensing="cam", trial_id="t1")
    b = Trial(np.ones((200, 3)), 100.0, ("x", "y", "z"), sensing="bend", trial_id="t1")
    f = fuse_raw([a, b])
    np.testing.assert_array_equal(f.data, np.hstack([a.data, b.data]))
    assert f.channels == ("cam/c0", "cam/c1", "bend/x", "bend/y", "bend/z")


def test_fuse_averages_fast_samples_inside_each_slow_frame():
    slow = Trial(np.zeros((10, 1)), 10.0, ("s",), sensing="cam")
    xf = np.random.default_rng(0).normal(size=(40, 1))
    fast = Trial(xf, 40.0, ("f",), sensing="bend")
    out = fuse_raw([slow, fast]).data[:, 1]
    # slow frame k covers [k/10 - 0.05, k/10 + 0.05): fast samples 4k-2 .. 4k+1
    assert out[0] == pytest.approx(xf[0:2, 0].mean())
    for k in range(1, 10):
        assert out[k] == pytest.approx(xf[4 * k - 2:4 * k + 2, 0].mean())


def test_fuse_rejects_misaligned_streams():
    a = Trial(np.zeros((30, 1)), 10.0, ("s",), sensing="cam")
    b = Trial(np.zeros((200, 1)), 100.0, ("f",), sensing="bend")
    with pytest.raises(S2LDataError, match="not aligned"):
        fuse_raw([a, b])
    c = Trial(np.zeros((30, 1)), 10.0, ("s",), trial_id="t1")
    d = Trial(np.zeros((300, 1)), 100.0, ("f",), trial_id="t2")
    with pytest.raises(S2LDataError, match="disagree"):
        fuse_raw([c, d])


def test_summary_fusion_concatenates_xi_per_stream(synth):
    cams = synth(["coor1", "coor2"] * 3, T=50, C=2, fs=50.0, seed=1, as_trial=True, sensing="cam")
    bends = synth(["coor1", "coor2"] * 3, T=200, C=3, fs=200.0, seed=2, as_trial=True, sensing="bend")
    fused = list(zip(cams, bends))
    ro = Readout("summary").fit(fused, np.arange(6.0))
    F = ro.features(fused)
    np.testing.assert_allclose(F[0], np.concatenate([dynamic_summary(cams[0]), dynamic_summary(bends[0])]))
    assert ro.feature_names[0] == "cam/cam0:mean" and ro.feature_names[16] == "bend/bend0:mean"
    raw = Readout("raw").fit(fused, np.arange(6.0))
    assert raw.n_features == 5 and raw.channels == ["cam/cam0", "cam/cam1", "bend/bend0", "bend/bend1", "bend/bend2"]
    assert raw.predict(fused).shape == (6, 1)

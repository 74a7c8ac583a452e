"""Dynamic summary xi (paper eq. eq-summary) and input validation."""

import numpy as np
import pytest

from s2l_inference.core import (
    SUMMARY_STATS,
    S2LConfigError,
    S2LDataError,
    Trial,
    dynamic_summary,
    segment_lengths,
    summary_feature_names,
    summary_matrix,
)


def test_hand_computed_single_channel():
    x = np.arange(10.0)  # T=10: early = late = round_half_up(3.5) = 4 frames
    xi = dynamic_summary(x)
    expected = [4.5, np.sqrt(8.25),          # full: mean, population std
                1.5, np.sqrt(1.25),          # early [0,1,2,3]
                7.5, np.sqrt(1.25),          # late  [6,7,8,9]
                6.0,                         # late mean - early mean
                np.sqrt(28.5)]               # RMS of the signal itself
    np.testing.assert_allclose(xi, expected, rtol=0, atol=1e-12)


def test_population_std_not_sample_std():
    xi = dynamic_summary(np.array([0.0, 2.0, 0.0, 2.0]), early=0.5, late=0.5)
    assert xi[1] == pytest.approx(1.0)            # ddof=1 would give 1.1547
    assert xi[3] == pytest.approx(1.0) and xi[5] == pytest.approx(1.0)


def test_channel_major_order_and_names():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(50, 1))
    x = np.hstack([a, 10 * a + 1, -a])
    xi = dynamic_summary(x)
    assert xi.shape == (24,)
    np.testing.assert_allclose(xi[:8], dynamic_summary(a))
    np.testing.assert_allclose(xi[8:16], dynamic_summary(10 * a + 1))
    np.testing.assert_allclose(xi[16:], dynamic_summary(-a))
    names = summary_feature_names(["b1", "b2", "b3"])
    assert names[:8] == [f"b1:{s}" for s in SUMMARY_STATS] and names[8] == "b2:mean"
    assert SUMMARY_STATS == ("mean", "std", "early_mean", "early_std", "late_mean", "late_std", "drift", "rms")


def test_fractions_are_configurable_and_rounded_half_up():
    assert segment_lengths(10, 0.2, 0.5) == (2, 5)
    assert segment_lengths(3000) == (1050, 1050)
    assert segment_lengths(7, 0.35, 0.35) == (2, 2)   # 2.45 -> 2
    assert segment_lengths(10, 0.25, 0.45) == (3, 5)  # halves go up, not to even
    x = np.arange(10.0)
    xi = dynamic_summary(x, early=0.2, late=0.5)
    assert xi[2] == pytest.approx(0.5) and xi[4] == pytest.approx(7.0) and xi[6] == pytest.approx(6.5)


def test_batch_matches_single_for_equal_and_unequal_lengths():
    rng = np.random.default_rng(0)
    eq = [rng.normal(size=(300, 5)) + i for i in range(7)]
    np.testing.assert_allclose(summary_matrix(eq), np.array([dynamic_summary(a) for a in eq]), atol=1e-12)
    uneq = [rng.normal(size=(100 + 13 * i, 3)) for i in range(4)]
    np.testing.assert_allclose(summary_matrix(uneq), np.array([dynamic_summary(a) for a in uneq]), atol=1e-12)


def test_trial_input_equals_array_input():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(120, 2))
    assert np.array_equal(dynamic_summary(Trial(x, 100.0)), dynamic_summary(x))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_samples_are_rejected_with_position(bad):
    x = np.zeros((20, 3))
    x[7, 2] = bad
    with pytest.raises(S2LDataError, match=r"non-finite.*frame 7, channel 2"):
        dynamic_summary(x)


def test_bad_shapes_and_fractions():
    with pytest.raises(S2LDataError, match="shape"):
        dynamic_summary(np.zeros((2, 3, 4)))
    with pytest.raises(S2LDataError, match="empty"):
        dynamic_summary(np.zeros((0, 3)))
    with pytest.raises(S2LConfigError, match="early"):
        dynamic_summary(np.zeros((10, 1)), early=0.0)
    with pytest.raises(S2LConfigError, match="late"):
        dynamic_summary(np.zeros((10, 1)), late=1.5)
    with pytest.raises(S2LDataError, match="too short"):
        dynamic_summary(np.zeros((1, 1)))
    with pytest.raises(S2LDataError, match="numeric"):
        dynamic_summary([["a", "b"]])


@pytest.mark.parametrize("T, early, late", [(3000, 0.35, 0.35), (10, 0.5, 0.5), (10, 0.7, 0.6), (101, 0.2, 0.3)])
def test_matches_direct_numpy_statistics_including_overlapping_parts(T, early, late):
    rng = np.random.default_rng(T)
    x = rng.normal(size=(T, 3)) * 5 + 100          # large offset: exposes one-pass cancellation
    ne, nl = segment_lengths(T, early, late)
    ref = []
    for v in x.T:
        e, l = v[:ne], v[T - nl:]
        ref += [v.mean(), v.std(), e.mean(), e.std(), l.mean(), l.std(), l.mean() - e.mean(), np.sqrt(np.mean(v ** 2))]
    # atol: the drift is a difference of two ~100 means, so its rounding is absolute, not relative
    np.testing.assert_allclose(dynamic_summary(x, early, late), ref, rtol=1e-12, atol=1e-11)

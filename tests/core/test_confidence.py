"""Split-conformal confidence (core/confidence.py): known answers, coverage, p-values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from s2l_inference.core import Readout, balanced_loo
from s2l_inference.core.confidence import ConformalCalibration, check_level
from s2l_inference.core.errors import InsufficientDataError, S2LConfigError, S2LDataError


def test_the_threshold_is_the_finite_sample_rank():
    cal = ConformalCalibration(np.arange(1.0, 20.0))          # scores 1..19, n = 19
    assert cal.threshold(0.9) == 18.0                          # ceil(20 * 0.9) = 18th smallest
    assert cal.threshold(0.5) == 10.0
    assert math.isinf(cal.threshold(0.99))                     # ceil(20 * 0.99) = 20 > n
    assert cal.p_values([0.5, 1.0, 18.5, 30.0]).tolist() == pytest.approx([1.0, 1.0, 2 / 20, 1 / 20])


def test_a_gaussian_readout_has_the_known_threshold_and_covers_at_the_level():
    """ybar = c + N(0, sigma^2) in 1-D: the 90 % threshold is sigma * z(0.95) = 1.645 sigma, and
    sets built from it contain the true target of new trials 90 % of the time."""
    rng = np.random.default_rng(4)
    sigma = 0.3
    cal = ConformalCalibration.from_outputs(rng.normal(0, sigma, (4000, 1)), np.zeros((4000, 1)))
    assert cal.threshold(0.9) == pytest.approx(1.6449 * sigma, rel=0.03)
    targets = np.arange(-4.0, 5.0)[:, None]                     # bar-like cells one apart
    true = rng.integers(0, 9, 5000)
    y = targets[true, 0] + rng.normal(0, sigma, 5000)
    dist = np.abs(y[:, None] - targets[None, :, 0])
    cover, size = cal.coverage(dist, true, 0.9)
    assert cover == pytest.approx(0.9, abs=0.015)
    assert 0.9 < size < 1.1          # threshold 0.49 < half a cell: at most one target, sometimes none


def test_coverage_is_at_least_the_level_for_any_small_calibration_set():
    """The finite-sample guarantee: with n exchangeable scores and one more, the new one is
    within the threshold with probability in [level, level + 1/(n+1)]."""
    rng = np.random.default_rng(7)
    n, reps = 19, 20000
    s = rng.exponential(size=(reps, n + 1))
    hits = [s[r, n] <= ConformalCalibration(s[r, :n]).threshold(0.9) for r in range(reps)]
    assert 0.9 - 0.006 <= np.mean(hits) <= 0.9 + 1 / (n + 1) + 0.006


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 10, allow_nan=False), min_size=1, max_size=60),
       st.floats(0.05, 0.95))
def test_p_values_and_sets_agree(scores, level):
    cal = ConformalCalibration(np.array(scores))
    d = np.linspace(0, 11, 23)
    p = cal.p_values(d)
    assert np.all((p > 0) & (p <= 1)) and np.all(np.diff(p) <= 0)   # farther = less typical
    inside = cal.prediction_set(d, level)
    # a distance is in the set exactly when fewer than (1 - level) of the n + 1 are beyond it
    if math.isfinite(cal.threshold(level)):
        assert np.all(inside == (d <= cal.threshold(level)))
    else:
        assert inside.all()


def test_confidence_is_one_minus_the_runner_ups_p_value():
    cal = ConformalCalibration(np.linspace(0.01, 1.0, 99))      # n = 99
    far = cal.confidence([0.05, 3.0, 4.0])                      # runner-up beyond every score
    assert far == pytest.approx(1 - 1 / 100)
    near = cal.confidence([0.4, 0.45, 3.0])                     # runner-up typical: low confidence
    assert near < 0.6
    assert cal.confidence(np.array([[0.05, 3.0], [0.4, 0.45]])).shape == (2,)
    assert cal.confidence([0.2]) == 1.0                         # one candidate: nothing to confuse
    assert cal.credibility([5.0, 6.0]) == pytest.approx(1 / 100)


def test_calibration_from_the_papers_loo_covers_held_out_trials(synth):
    """End to end on synthetic ringdowns: calibrate on the balanced LOO of 80 trials, then the
    readout trained on them decodes 400 new trials of the same process."""
    labels = ["coor1", "coor2", "coor3", "coor4"] * 120
    trials = synth(labels, seed=1, noise=1.5)
    train, new = trials[:80], trials[80:]
    res = balanced_loo(train, labels[:80], "cross", representation="raw")
    cal = ConformalCalibration.from_validation(res)
    assert cal.n == 80
    ro = Readout("raw").fit_labels(train, labels[:80], "cross")
    dec = ro.decode(ro.predict(new))
    assert 0 < sum(a != b for a, b in zip(dec.labels, labels[80:]))   # a case with errors to cover
    true = [dec.candidates.index(l) for l in labels[80:]]
    cover, size = cal.coverage(dec.distances, true)
    assert 0.85 <= cover <= 0.96 and size < 4


@pytest.mark.parametrize("bad", [0, 1, -0.1, 1.5, "high", None])
def test_a_level_outside_0_1_is_a_clear_error(bad):
    with pytest.raises(S2LConfigError, match="coverage level"):
        check_level(bad)


def test_bad_scores_are_refused():
    with pytest.raises(InsufficientDataError):
        ConformalCalibration(np.array([]))
    with pytest.raises(S2LDataError):
        ConformalCalibration(np.array([0.1, np.nan]))
    with pytest.raises(S2LDataError, match="shape"):
        ConformalCalibration.from_outputs(np.zeros((3, 2)), np.zeros((3, 1)))

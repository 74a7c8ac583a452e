"""The out-of-distribution flag (core/novelty.py): held-out threshold, false alarms, detection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from s2l_inference.core import as_scheme, summary_matrix
from s2l_inference.core.errors import InsufficientDataError, S2LConfigError, S2LDataError
from s2l_inference.core.novelty import NoveltyModel


def _correlated(rng, n, D, shift=0.0):
    A = np.random.default_rng(99).normal(size=(D, D)) / math.sqrt(D)   # one fixed process
    return rng.normal(size=(n, D)) @ A.T * np.linspace(0.5, 3.0, D) + 10.0 + shift


def test_the_held_out_threshold_keeps_false_alarms_at_the_level_on_new_windows():
    rng = np.random.default_rng(1)
    model = NoveltyModel.fit(_correlated(rng, 120, 8), np.zeros((120, 1)))
    assert model.n == 120 and model.threshold() == model.held_out[math.ceil(121 * 0.95) - 1]
    alarms = model.is_ood(_correlated(rng, 4000, 8)).mean()
    assert 0.02 <= alarms <= 0.09          # 5 % nominal, n = 120 (jackknife: approximate)


def test_more_features_than_windows_still_gives_a_usable_flag():
    """96 summary features from 40 windows: the sample covariance is singular, Ledoit-Wolf is not."""
    rng = np.random.default_rng(2)
    model = NoveltyModel.fit(_correlated(rng, 40, 96), np.zeros((40, 1)))
    new = model.is_ood(_correlated(rng, 2000, 96)).mean()
    shifted = model.is_ood(_correlated(rng, 500, 96, shift=1.5)).mean()
    assert new <= 0.12 and shifted >= 0.95


def test_a_window_unlike_the_training_windows_is_flagged():
    rng = np.random.default_rng(3)
    F = _correlated(rng, 80, 12)
    model = NoveltyModel.fit(F, np.zeros((80, 1)))
    odd = F[:50].copy()
    odd[:, 3] *= 1.6                       # one statistic of one channel far off (a new mode)
    assert model.is_ood(odd).mean() >= 0.95
    assert not model.is_ood(F).all()       # the training windows themselves are mostly inside
    assert model.is_ood(np.full((1, 12), np.nan))[0]   # a non-finite window is never "inside"


def test_a_constant_feature_is_left_out():
    rng = np.random.default_rng(4)
    F = _correlated(rng, 60, 6)
    F[:, 2] = 5.0
    model = NoveltyModel.fit(F, np.zeros((60, 1)))
    assert not model.active[2] and model.precision.shape == (5, 5)
    G = F[:5].copy()
    G[:, 2] = 123.0                         # the dropped feature does not enter the score
    assert model.score(G) == pytest.approx(model.score(F[:5]))


def test_on_ringdown_windows_another_object_is_flagged(synth):
    """Summary features of synthetic ringdowns: windows of the trained process pass, windows of
    another coupling (another object) are flagged."""
    labels = ["coor1", "coor2", "coor3", "coor4"] * 20
    T = as_scheme("cross").targets_for(labels)
    model = NoveltyModel.fit(summary_matrix(synth(labels, seed=1, noise=0.3)), T)
    same = model.is_ood(summary_matrix(synth(labels * 3, seed=1, noise=0.3)[80:])).mean()
    other = model.is_ood(summary_matrix(synth(labels, seed=5, noise=0.3))).mean()
    assert same <= 0.15 and other >= 0.95


def test_a_window_on_the_trend_beyond_the_trained_targets_is_in_distribution():
    """Features linear in the target, trained at t = -3 and +3: a window at t = +4 (Task III's
    extrapolation) lies on the trend and passes; one off the trend is flagged."""
    rng = np.random.default_rng(6)
    D = 20
    slope = rng.normal(size=D)

    def windows(t, n, off=0.0):
        return 5.0 + np.outer(np.full(n, t), slope) + rng.normal(size=(n, D)) * 0.3 + off * rng.normal(size=D)

    F = np.vstack([windows(-3, 30), windows(3, 30)])
    model = NoveltyModel.fit(F, np.r_[np.full(30, -3.0), np.full(30, 3.0)][:, None])
    assert model.is_ood(windows(4, 400)).mean() <= 0.1
    assert model.is_ood(windows(4, 400, off=2.0)).mean() >= 0.95


def test_bad_input_is_refused_clearly():
    with pytest.raises(InsufficientDataError, match=">= 3"):
        NoveltyModel.fit(np.zeros((2, 4)), np.zeros((2, 1)))
    with pytest.raises(S2LDataError, match="finite"):
        NoveltyModel.fit(np.array([[0.0, 1.0], [np.inf, 2.0], [1.0, 1.0]]), np.zeros((3, 1)))
    model = NoveltyModel.fit(np.random.default_rng(0).normal(size=(10, 3)), np.zeros((10, 1)))
    with pytest.raises(S2LDataError, match="model has 3"):
        model.score(np.zeros((1, 4)))
    with pytest.raises(S2LConfigError):
        model.threshold(1.5)
    assert math.isinf(model.threshold(0.01))   # 10 windows cannot set a 1 % threshold

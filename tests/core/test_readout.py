"""Readout: hand-computed pinv cases, a literal oracle, properties, bad input."""

import numpy as np
import pytest

from s2l_inference.core import (
    InsufficientDataError,
    ModelCompatibilityError,
    NotFittedError,
    Readout,
    S2LConfigError,
    S2LDataError,
    Trial,
    cross_scheme,
    dynamic_summary,
    training_data_hash,
    window_trials,
)
from s2l_inference.core.readout import fit_design


def oracle(train, Y, test, representation):
    """Independent literal implementation of the paper's readout (z-score, bias, np.linalg.pinv,
    frame average for raw)."""
    Y = np.asarray(Y, float).reshape(len(train), -1)
    if representation == "summary":
        X, Yr = np.array([dynamic_summary(t) for t in train]), Y
        tests = [dynamic_summary(t)[None] for t in test]
    else:
        X, Yr = np.vstack(train), np.repeat(Y, [len(t) for t in train], axis=0)
        tests = [np.asarray(t, float) for t in test]
    mu, sd = X.mean(0), X.std(0)
    A = np.column_stack([np.ones(len(X)), (X - mu) / sd])
    C = np.linalg.pinv(A) @ Yr
    return np.array([(np.column_stack([np.ones(len(x)), (x - mu) / sd]) @ C).mean(0) for x in tests])


def test_hand_computed_three_trial_ols():
    # one feature x = 0, 1, 2 and targets 1, 3, 5: z = (x - 1)/sqrt(2/3), y = 3 + 2 (x - 1)
    p = fit_design(np.array([[0.0], [1.0], [2.0]]), np.array([[1.0], [3.0], [5.0]]))
    np.testing.assert_allclose(p.mean, [1.0])
    np.testing.assert_allclose(p.scale, [np.sqrt(2 / 3)])
    np.testing.assert_allclose(p.coef[:, 0], [3.0, 2 * np.sqrt(2 / 3)], atol=1e-12)
    np.testing.assert_allclose(p.predict(np.array([[3.0]])), [[7.0]], atol=1e-12)


def test_hand_computed_minimum_norm_two_trials_two_features():
    # z = [[-1, -1], [1, 1]]: any w1 + w2 = 1 fits; the pseudoinverse picks w = [0.5, 0.5]
    p = fit_design(np.array([[0.0, 0.0], [2.0, 4.0]]), np.array([[-1.0], [1.0]]))
    np.testing.assert_allclose(p.coef[:, 0], [0.0, 0.5, 0.5], atol=1e-12)


def test_hand_computed_raw_frames_are_rows_and_output_is_frame_mean():
    # frames 0,2 (target 0) and 4,6 (target 1): mean 3, var 5, w = 1/sqrt(5), bias 0.5
    trials = [np.array([[0.0], [2.0]]), np.array([[4.0], [6.0]])]
    ro = Readout("raw").fit(trials, [[0.0], [1.0]])
    np.testing.assert_allclose(ro.coef_[:, 0], [0.5, 1 / np.sqrt(5)], atol=1e-12)
    np.testing.assert_allclose(ro.predict(trials)[:, 0], [0.1, 0.9], atol=1e-12)
    np.testing.assert_allclose(ro.predict([np.array([[3.0], [3.0]])]), [[0.5]], atol=1e-12)


@pytest.mark.parametrize("representation", ["summary", "raw"])
@pytest.mark.parametrize("n_trials", [6, 24])   # 6 x 24 summary features: under-determined
def test_matches_literal_oracle(synth, representation, n_trials):
    labels = [f"coor{1 + i % 4}" for i in range(n_trials)]
    tr = synth(labels, T=120, C=3, seed=n_trials, noise=0.2)
    test = synth(labels[:5], T=120, C=3, seed=99, noise=0.2)
    Y = cross_scheme().targets_for(labels)
    ro = Readout(representation).fit(tr, Y)
    np.testing.assert_allclose(ro.predict(test), oracle(tr, Y, test, representation), atol=1e-9)


@pytest.mark.parametrize("representation", ["summary", "raw"])
def test_constant_and_zero_channels_get_zero_weight(synth, representation):
    labels = [f"coor{1 + i % 4}" for i in range(12)]
    tr = synth(labels, T=100, C=3, seed=4)
    Y = cross_scheme().targets_for(labels)
    # values whose float mean is inexact, so the computed std is ~1e-16, not 0 (12 x 0.7 for
    # summary rows, 1200 x 2.9 for raw frames): the rule must still call them constant
    const = 0.7 if representation == "summary" else 2.9
    aug = [np.hstack([t, np.full((100, 1), const), np.zeros((100, 1))]) for t in tr]
    ro = Readout(representation).fit(aug, Y)
    ref = Readout(representation).fit(tr, Y)
    assert np.isfinite(ro.coef_).all()
    per = 8 if representation == "summary" else 1
    inactive = ~ro.params.active
    assert inactive[3 * per:].all()
    np.testing.assert_array_equal(ro.weights_[3 * per:], 0.0)
    np.testing.assert_array_equal(ro.params.scale[3 * per:], 1.0)
    test = [np.hstack([t, np.full((100, 1), -7.0), np.ones((100, 1))]) for t in tr[:3]]  # differs from training
    np.testing.assert_allclose(ro.predict(test), ref.predict(tr[:3]), atol=1e-10)


def test_summary_invariant_to_per_channel_gain(synth):
    labels = [f"coor{1 + i % 4}" for i in range(16)]
    tr = synth(labels, T=150, C=4, seed=5, noise=0.2)
    Y = cross_scheme().targets_for(labels)
    g = np.array([3.0, -0.5, 1e-3, 250.0])
    a = Readout("summary").fit(tr, Y).predict(tr[:6])
    b = Readout("summary").fit([t * g for t in tr], Y).predict([t * g for t in tr[:6]])
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_raw_invariant_to_per_channel_gain_and_offset(synth):
    labels = [f"coor{1 + i % 4}" for i in range(16)]
    tr = synth(labels, T=150, C=4, seed=6, noise=0.2)
    Y = cross_scheme().targets_for(labels)
    g, o = np.array([3.0, -0.5, 1e-3, 250.0]), np.array([1e4, -2.0, 0.5, 3e3])
    a = Readout("raw").fit(tr, Y).predict(tr[:6])
    b = Readout("raw").fit([t * g + o for t in tr], Y).predict([t * g + o for t in tr[:6]])
    np.testing.assert_allclose(a, b, atol=1e-9)


@pytest.mark.parametrize("representation", ["summary", "raw"])
def test_invariant_to_trial_order(synth, representation):
    labels = [f"coor{1 + i % 4}" for i in range(12)]
    tr = synth(labels, T=100, C=3, seed=7)
    Y = cross_scheme().targets_for(labels)
    perm = np.random.default_rng(0).permutation(12)
    a = Readout(representation).fit(tr, Y)
    b = Readout(representation).fit([tr[i] for i in perm], Y[perm])
    np.testing.assert_allclose(a.coef_, b.coef_, atol=1e-10)
    assert a.train_data_sha256 != b.train_data_sha256   # the hash records the order


@pytest.mark.parametrize("representation", ["summary", "raw"])
def test_ridge_matches_closed_form(synth, representation):
    labels = [f"coor{1 + i % 4}" for i in range(12)]
    tr = synth(labels, T=80, C=3, seed=8)
    Y = cross_scheme().targets_for(labels)
    lam = 0.3
    ro = Readout(representation, ridge=lam).fit(tr, Y)
    X = np.array([dynamic_summary(t) for t in tr]) if representation == "summary" else np.vstack(tr)
    Yr = Y if representation == "summary" else np.repeat(Y, 80, axis=0)
    Z = (X - X.mean(0)) / X.std(0)
    n = len(Z)
    W = np.linalg.solve(Z.T @ Z / n + lam * np.eye(Z.shape[1]), Z.T @ (Yr - Yr.mean(0)) / n)
    np.testing.assert_allclose(ro.weights_, W, atol=1e-9)
    np.testing.assert_allclose(ro.bias_, Yr.mean(0), atol=1e-12)
    ols = Readout(representation).fit(tr, Y)
    assert np.linalg.norm(ro.weights_) < np.linalg.norm(ols.weights_)
    with pytest.raises(S2LConfigError, match="ridge"):
        Readout(representation, ridge=-1.0)


def test_bad_training_input(synth):
    tr = synth(["coor1", "coor2", "coor3"], T=50, C=3)
    Y = cross_scheme().targets_for(["coor1", "coor2", "coor3"])
    bad = [t.copy() for t in tr]
    bad[1][10, 0] = np.nan
    with pytest.raises(S2LDataError, match=r"trial 1: .*non-finite"):
        Readout().fit(bad, Y)
    with pytest.raises(S2LDataError, match=r"trial 2 does not match trial 0: .*3 channels expected, got 2"):
        Readout().fit([tr[0], tr[1], tr[2][:, :2]], Y)
    with pytest.raises(S2LDataError, match=r"shape \(3, k\)"):
        Readout().fit(tr, Y[:2])
    with pytest.raises(S2LDataError, match="NaN"):
        Readout().fit(tr, np.array([[np.nan, 0], [0, 1], [1, 0]]))
    with pytest.raises(InsufficientDataError, match="at least 2"):
        Readout().fit(tr[:1], Y[:1])
    with pytest.raises(S2LDataError, match="single trial"):
        Readout().fit(tr[0], Y)
    with pytest.raises(S2LConfigError, match="representation"):
        Readout("pca")


def test_prediction_checks(synth):
    labels = ["coor1", "coor2", "coor3", "coor4"] * 2
    trials = synth(labels, T=60, C=3, as_trial=True)
    with pytest.raises(NotFittedError):
        Readout().predict(trials)
    ro = Readout().fit_labels(trials, None, "cross")
    with pytest.raises(ModelCompatibilityError, match="3 channels expected, got 2"):
        ro.predict([trials[0].data[:, :2]])
    renamed = trials[0].replace(channels=("bend0", "bend1", "X"))
    with pytest.raises(ModelCompatibilityError, match=r"missing \['bend2'\].*unexpected \['X'\]"):
        ro.predict([renamed])
    swapped = trials[0].replace(data=trials[0].data[:, [1, 0, 2]], channels=("bend1", "bend0", "bend2"))
    with pytest.raises(ModelCompatibilityError, match="different order"):
        ro.predict([swapped])
    with pytest.raises(ModelCompatibilityError, match="sample rate 100 Hz expected, got 50 Hz"):
        ro.predict([trials[0].replace(sample_rate=50.0)])
    with pytest.raises(ModelCompatibilityError, match=r"\(59,\) frames per stream.*\(60,\)"):
        ro.predict([trials[0].data[:59]])
    assert ro.predict([trials[0].data[:59]], check_length=False).shape == (1, 2)
    np.testing.assert_allclose(ro.predict_one(trials[3]), ro.predict(trials)[3], atol=1e-14)
    assert ro.predict_labels(trials).labels == tuple(labels)


def test_fit_records_provenance(synth):
    labels = ["coor1", "coor2", "coor3", "coor4"] * 2
    full = synth(labels, T=100, C=3, as_trial=True, shake_s=0.5)
    win = window_trials(full, window_s=0.8, delay_s=0.1)
    ro = Readout().fit_labels(win, labels, cross_scheme())
    assert ro.train_trial_ids == [f"t{i:03d}" for i in range(8)]
    assert ro.window.window_s == 0.8 and ro.window.delay_s == 0.1
    assert ro.channels == ["bend0", "bend1", "bend2"] and ro.sample_rate == 100.0
    assert ro.n_frames == (80,)
    assert ro.train_data_sha256 == training_data_hash(win, cross_scheme().targets_for(labels))
    changed = [w.replace(data=w.data + (i == 3) * 1e-9) for i, w in enumerate(win)]
    assert training_data_hash(changed, cross_scheme().targets_for(labels)) != ro.train_data_sha256
    arr = Readout().fit([w.data for w in win], cross_scheme().targets_for(labels))
    assert arr.train_trial_ids[0] == "#0" and arr.channels is None


def test_single_trial_predict_accepts_1d_and_trial(synth):
    tr = synth(["coor1", "coor3"] * 3, T=40, C=1)
    ro = Readout("summary").fit(tr, np.arange(6.0))
    np.testing.assert_allclose(ro.predict_one(tr[2][:, 0]), ro.predict(tr)[2])
    assert ro.predict_one(Trial(tr[2], 10.0)).shape == (1,)


@pytest.mark.parametrize("representation", ["summary", "raw"])
def test_collinear_channels_get_the_minimum_norm_solution(synth, representation):
    labels = [f"coor{1 + i % 4}" for i in range(16)]
    tr = synth(labels, T=100, C=3, seed=9, noise=0.3)
    Y = cross_scheme().targets_for(labels)
    dup = [np.hstack([t, t[:, :1], 2 * t[:, :1] - t[:, 1:2]]) for t in tr]   # exact duplicate + combination
    ro = Readout(representation).fit(dup, Y)
    np.testing.assert_allclose(ro.predict(dup), oracle(dup, Y, dup, representation), atol=1e-9)
    per = 8 if representation == "summary" else 1
    # a duplicated column shares its weight equally with the original (minimum norm)
    np.testing.assert_allclose(ro.weights_[:per], ro.weights_[3 * per:4 * per], atol=1e-9)
    assert np.abs(ro.weights_).max() < 1e3

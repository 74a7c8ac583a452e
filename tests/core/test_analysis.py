"""Spectral Fisher ratio, PLS projections, window-length sweep."""

import numpy as np
import pytest

from s2l_inference.core import (
    S2LConfigError,
    S2LDataError,
    WindowError,
    dynamic_summary,
    fisher_area,
    pls_projection,
    spectral_fisher_ratio,
    window_sweep,
)
from s2l_inference.core.analysis import pls_raw, pls_summary


def fisher_oracle(trials, labels, fs, eps):
    """The paper's J_m(f), written with explicit loops over trials."""
    S = [np.log(1 + np.abs(np.fft.rfft(x, axis=0))) for x in trials]
    N, c = len(S), S[0].shape[1]
    classes = sorted(set(labels))
    mu_k = {k: np.mean([S[i] for i in range(N) if labels[i] == k], axis=0) for k in classes}
    mu = np.mean(S, axis=0)
    num = sum(np.sum((mu_k[labels[i]] - mu) ** 2, axis=1) / c for i in range(N)) / N
    den = sum(np.sum((S[i] - mu_k[labels[i]]) ** 2, axis=1) / c for i in range(N)) / N
    return np.fft.rfftfreq(len(trials[0]), 1 / fs), num / (den + eps)


def test_fisher_ratio_matches_paper_formula():
    rng = np.random.default_rng(0)
    labels = ["a", "b", "c"] * 4 + ["a"]
    trials = [rng.normal(size=(64, 3)) + (ord(l) - 97) for l in labels]
    fs = spectral_fisher_ratio(trials, labels, sample_rate=32.0, eps=1e-6)
    f, J = fisher_oracle(trials, labels, 32.0, 1e-6)
    np.testing.assert_allclose(fs.freqs, f)
    np.testing.assert_allclose(fs.J, J, rtol=1e-12)


def test_fisher_ratio_peaks_at_class_dependent_frequency():
    rng = np.random.default_rng(1)
    t = np.arange(256) / 64.0
    labels = ["lo", "hi"] * 6
    trials = [np.column_stack([np.sin(2 * np.pi * (5 if l == "lo" else 11) * t)] * 2)
              + 0.1 * rng.normal(size=(256, 2)) for l in labels]
    fs = spectral_fisher_ratio(trials, labels, 64.0)
    top = set(np.round(fs.freqs[np.argsort(fs.J)[-2:]]).tolist())
    assert top == {5.0, 11.0}
    same = spectral_fisher_ratio(trials, ["a", "a", "b", "b"] * 3, 64.0)  # labels unrelated to content
    assert same.J.max() < 0.2 * fs.J.max()


def test_fisher_area_trapezoid_with_band_edges():
    f = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    assert fisher_area(f, np.full(5, 2.0), 1.0, 3.0) == pytest.approx(4.0)
    assert fisher_area(f, f.copy(), 0.5, 2.5) == pytest.approx((2.5 ** 2 - 0.5 ** 2) / 2)
    assert fisher_area(f, f.copy()) == pytest.approx(8.0)
    with pytest.raises(S2LConfigError, match="band"):
        fisher_area(f, f, 3.0, 1.0)


def test_fisher_ratio_errors():
    with pytest.raises(S2LDataError, match="same window length"):
        spectral_fisher_ratio([np.zeros((10, 1)), np.zeros((12, 1))], ["a", "b"], 10.0)
    with pytest.raises(S2LDataError, match="two classes"):
        spectral_fisher_ratio([np.zeros((10, 1))] * 2, ["a", "a"], 10.0)


def test_pls_first_direction_maximises_squared_covariance():
    rng = np.random.default_rng(2)
    X = rng.normal(size=(30, 6)) @ rng.normal(size=(6, 6))
    y = X[:, 0] - 2 * X[:, 3] + 0.5 * rng.normal(size=30)
    res = pls_projection(X, y, n_components=2)
    Xc, yc = X - X.mean(0), y - y.mean()
    w = Xc.T @ yc
    np.testing.assert_allclose(res.weights[:, 0], w / np.linalg.norm(w), atol=1e-12)
    best = np.cov(Xc @ res.weights[:, 0], y)[0, 1] ** 2
    V = rng.normal(size=(6, 2000))
    V /= np.linalg.norm(V, axis=0)
    assert (np.cov(np.vstack([(Xc @ V).T, y]))[-1, :-1] ** 2).max() <= best + 1e-9
    assert abs(res.scores[:, 0] @ res.scores[:, 1]) < 1e-8 * np.linalg.norm(res.scores) ** 2
    assert res.scores[:, 0] @ yc > 0 and res.scores[:, 1] @ yc >= -1e-9
    np.testing.assert_allclose(res.transform(X), res.scores, atol=1e-9)


def test_pls_on_raw_and_summary(synth):
    labels = [-3, -2, 2, 3] * 4
    tr = synth(labels, "bar", T=80, C=3, seed=3)
    y = np.array(labels, float)
    raw = pls_raw(tr, y)
    assert raw.scores.shape == (16, 2) and raw.weights.shape == (240, 2)
    vec = np.array([x.T.ravel() for x in tr])
    np.testing.assert_allclose(raw.scores, pls_projection(vec, y).scores)
    summ = pls_summary(tr, y)
    np.testing.assert_allclose(summ.scores, pls_projection(np.array([dynamic_summary(x) for x in tr]), y).scores)
    with pytest.raises(S2LConfigError, match="n_components"):
        pls_projection(vec, y, n_components=16)


def test_window_sweep(synth):
    labels = [f"coor{1 + i % 4}" for i in range(12)]
    full = synth(labels, T=150, C=3, seed=4, as_trial=True, shake_s=0.3, noise=0.5)
    rows = window_sweep(full, None, "cross", [0.5, 1.0, 1.5], delay_s=0.0)
    assert [r.window_s for r in rows] == [0.5, 1.0, 1.5]
    assert all(r.total == 12 and r.counts == f"{r.correct}/12" for r in rows)
    assert rows[1].result.params["early"] == 0.35
    with pytest.raises(WindowError, match="short"):
        window_sweep(full, None, "cross", [1.0, 1.6])

"""Analyses of the paper: spectral Fisher ratio, PLS projections and the window-length sweep.

The spectral Fisher ratio J_m(f) and A_m (Task I, Fig. 3I/J), PLS projections
(eq. ``pls_projection``, Fig. 4F) and the window-length sweep (Fig. 6B).

Choices the paper leaves open (documented in docs/readout.md):

* FFT: ``numpy.fft.rfft`` of each channel over the whole window, unnormalised (numpy's default)
  and without de-meaning (so the DC bin carries the static deflection); ``demean=True`` removes it.
* J_m(f): the global mean is the mean over all N trials; eps defaults to 1e-12.
* A_m: trapezoidal integral over [f1, f2] with J linearly interpolated at the band edges.
* PLS: centred (not scaled, as in the equation's covariance) data; each direction is the leading
  left singular vector of X^T Y (for one target simply X^T y / ||X^T y||), then X is deflated by
  the component (NIPALS deflation). Signs are fixed so each score correlates positively with the
  first target. ``vec(X)`` stacks columns (channel-major), matching xi's order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import S2LConfigError, S2LDataError
from .features import prepare, raw_frames, summary_features
from .targets import as_scheme
from .trials import window_trials


@dataclass(frozen=True, eq=False)
class FisherSpectrum:
    """J_m(f) on the rFFT frequency grid, with its numerator and denominator."""

    freqs: np.ndarray     # (F,) Hz
    J: np.ndarray         # (F,)
    between: np.ndarray   # (F,) numerator
    within: np.ndarray    # (F,) denominator without eps
    eps: float

    def area(self, f1: float | None = None, f2: float | None = None) -> float:
        """A_m = integral of J over [f1, f2] (default: the whole spectrum)."""
        return fisher_area(self.freqs, self.J, f1, f2)


def log_spectrum(x: np.ndarray, demean: bool = False) -> np.ndarray:
    """s(f) = log(1 + |FFT{x}(f)|) per channel: (T, C) -> (T//2 + 1, C)."""
    if demean:
        x = x - x.mean(axis=0)
    return np.log1p(np.abs(np.fft.rfft(x, axis=0)))


def spectral_fisher_ratio(trials: Sequence[Any], labels: Sequence[Any], sample_rate: float,
                          eps: float = 1e-12, demean: bool = False) -> FisherSpectrum:
    """Frequency-resolved between-class / within-class separability J_m(f)."""
    prep = prepare(trials, what="trials")
    if len(prep) != len(labels):
        raise S2LDataError(f"{len(labels)} labels for {len(prep)} trials")
    if any(len(p.arrays) != 1 for p in prep):
        raise S2LDataError("the Fisher ratio is defined per sensing stream; pass one stream")
    lengths = {p.arrays[0].shape[0] for p in prep}
    if len(lengths) != 1:
        raise S2LDataError(f"all trials need the same window length for a common frequency grid, got {sorted(lengths)}")
    if not (np.isfinite(sample_rate) and sample_rate > 0):
        raise S2LConfigError(f"sample_rate must be positive, got {sample_rate!r}")
    labs = [str(l) for l in labels]
    classes = sorted(set(labs), key=labs.index)
    if len(classes) < 2:
        raise S2LDataError("the Fisher ratio needs at least two classes")
    S = np.stack([log_spectrum(p.arrays[0], demean) for p in prep])      # (N, F, C)
    n, _, c = S.shape
    mu = S.mean(axis=0)
    y = np.array([classes.index(l) for l in labs])
    mu_k = np.stack([S[y == k].mean(axis=0) for k in range(len(classes))])  # (K, F, C)
    between = (((mu_k[y] - mu) ** 2).sum(axis=2) / c).mean(axis=0)
    within = (((S - mu_k[y]) ** 2).sum(axis=2) / c).mean(axis=0)
    T = lengths.pop()
    return FisherSpectrum(np.fft.rfftfreq(T, 1.0 / sample_rate), between / (within + eps), between, within, float(eps))


def fisher_area(freqs: np.ndarray, J: np.ndarray, f1: float | None = None, f2: float | None = None) -> float:
    """A_m: the trapezoidal integral of J over [f1, f2] (default: the whole grid), J interpolated at the edges."""
    f = np.asarray(freqs, dtype=float)
    j = np.asarray(J, dtype=float)
    lo = f[0] if f1 is None else float(f1)
    hi = f[-1] if f2 is None else float(f2)
    if not (f[0] <= lo < hi <= f[-1]):
        raise S2LConfigError(f"band [{lo}, {hi}] Hz must satisfy {f[0]} <= f1 < f2 <= {f[-1]}")
    inside = (f > lo) & (f < hi)
    g = np.concatenate([[lo], f[inside], [hi]])
    v = np.concatenate([[np.interp(lo, f, j)], j[inside], [np.interp(hi, f, j)]])
    return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(g)))


@dataclass(frozen=True, eq=False)
class PLSResult:
    """A fitted PLS projection: scores of the training rows and the maps for new rows."""

    scores: np.ndarray     # (N, n_components)  t = X_c r
    weights: np.ndarray    # (D, n_components)  w_a (unit), directions in deflated space
    loadings: np.ndarray   # (D, n_components)  p_a
    rotations: np.ndarray  # (D, n_components)  r = W (P^T W)^-1, maps centred X to scores
    x_mean: np.ndarray
    x_scale: np.ndarray

    def transform(self, X: Any) -> np.ndarray:
        """Scores of new rows ``X`` (N, D) or (D,): centred and scaled as in the fit, then rotated."""
        Xc = (np.atleast_2d(np.asarray(X, dtype=float)) - self.x_mean) / self.x_scale
        return Xc @ self.rotations


def pls_projection(X: Any, y: Any, n_components: int = 2, scale: bool = False) -> PLSResult:
    """PLS of rows ``X`` (N, D) against targets ``y`` (N,) or (N, k) - paper eq. ``pls_projection``."""
    X = np.asarray(X, dtype=float)
    Y = np.asarray(y, dtype=float)
    Y = Y[:, None] if Y.ndim == 1 else Y
    if X.ndim != 2 or Y.ndim != 2 or X.shape[0] != Y.shape[0]:
        raise S2LDataError(f"PLS needs X (N, D) and y (N,) / (N, k) with the same N; got {X.shape}, {Y.shape}")
    if not (np.isfinite(X).all() and np.isfinite(Y).all()):
        raise S2LDataError("PLS input contains NaN/inf")
    n, d = X.shape
    if not (1 <= n_components <= min(n - 1, d)):
        raise S2LConfigError(f"n_components must be in 1..{min(n - 1, d)} for {n} samples x {d} features")
    mean = X.mean(axis=0)
    sd = X.std(axis=0) if scale else np.ones(d)
    sd = np.where(sd > 0, sd, 1.0)
    Xa = (X - mean) / sd
    Yc = Y - Y.mean(axis=0)
    W, P, T = np.zeros((d, n_components)), np.zeros((d, n_components)), np.zeros((n, n_components))
    for a in range(n_components):
        M = Xa.T @ Yc
        if Yc.shape[1] == 1:
            w = M[:, 0]
        else:
            w = np.linalg.svd(M, full_matrices=False)[0][:, 0]
        nw = np.linalg.norm(w)
        if nw == 0:
            raise S2LDataError(f"PLS component {a + 1}: no covariance left between X and y")
        w = w / nw
        t = Xa @ w
        s = np.sign(t @ Yc[:, 0]) or 1.0
        w, t = w * s, t * s
        p = Xa.T @ t / (t @ t)
        Xa = Xa - np.outer(t, p)
        W[:, a], P[:, a], T[:, a] = w, p, t
    R = W @ np.linalg.inv(P.T @ W)
    return PLSResult(T, W, P, R, mean, sd)


def pls_raw(trials: Sequence[Any], y: Any, n_components: int = 2, scale: bool = False) -> PLSResult:
    """PLS of vec(X^(i)) (columns stacked, i.e. channel-major) against y."""
    prep = prepare(trials, what="trials")
    lengths = {p.n_frames for p in prep}
    if len(lengths) != 1:
        raise S2LDataError("vec(X) PLS needs windows of equal length")
    return pls_projection(np.array([raw_frames(p).T.ravel() for p in prep]), y, n_components, scale)


def pls_summary(trials: Sequence[Any], y: Any, n_components: int = 2, scale: bool = False,
                early: float = 0.35, late: float = 0.35) -> PLSResult:
    """PLS of the dynamic-summary vectors xi against y."""
    return pls_projection(summary_features(prepare(trials, what="trials"), early, late), y, n_components, scale)


@dataclass(frozen=True, eq=False)
class WindowSweepRow:
    """One window length of :func:`window_sweep`: its correct count and the protocol's result."""

    window_s: float
    correct: int
    total: int
    result: Any

    @property
    def accuracy(self) -> float:
        """The fraction correct, correct / total."""
        return self.correct / self.total

    @property
    def counts(self) -> str:
        """The count as text, e.g. "7/12"."""
        return f"{self.correct}/{self.total}"


def window_sweep(trials: Sequence[Any], labels: Sequence[Any] | None, targets_by_label: Any,
                 window_lengths: Sequence[float], delay_s: float = 0.0,
                 protocol: Callable[..., Any] | None = None, **protocol_kw: Any) -> list[WindowSweepRow]:
    """Accuracy versus window length (Fig. 6B).

    Windows the (full) trials with each length and runs ``protocol`` (default
    :func:`balanced_loo`). A window that does not fit is an error.
    """
    from .validation import balanced_loo
    proto = balanced_loo if protocol is None else protocol
    scheme = as_scheme(targets_by_label)
    if not window_lengths:
        raise S2LConfigError("window_lengths is empty")
    rows = []
    for w in window_lengths:
        res = proto(window_trials(trials, float(w), delay_s), labels, scheme, **protocol_kw)
        rows.append(WindowSweepRow(float(w), res.correct, res.total, res))
    return rows


__all__ = [
    "FisherSpectrum", "spectral_fisher_ratio", "fisher_area", "log_spectrum", "PLSResult",
    "pls_projection", "pls_raw", "pls_summary", "WindowSweepRow", "window_sweep",
]

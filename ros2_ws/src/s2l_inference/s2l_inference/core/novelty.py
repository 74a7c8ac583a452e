"""Out-of-distribution flag: how unlike the training windows a new window is (issue 14).

A readout answers for any window it is given, also for a container it was not trained on, a
payload outside the trained masses or no payload at all. The flag measures the window's
dynamic summary xi (whatever the readout's representation: xi describes the ringdown's bias,
oscillation and decay, which is what changes with the object) against the training windows,
*given the targets*: a linear readout assumes that a window's features are an affine function
of its target plus noise, ``z = mu + W^T t + e``, so a window at an offset it was not trained on
(Task III's +4 from +-3) is in distribution when its features lie where the training windows'
trend puts them. What the readout cannot represent is flagged:

* z-score xi with the training mean and std (constant features dropped);
* fit ``mu`` and ``W`` by least squares on the training windows' targets; ``e`` are the
  residuals, with a Ledoit-Wolf shrinkage covariance (``sklearn.covariance.LedoitWolf``: 96
  summary features from 24-80 trials need shrinkage), precision ``P``;
* the **score** of a window is its Mahalanobis distance to the nearest point of that trend,
  ``min_t (z - mu - W^T t)^T P (z - mu - W^T t)``, over any target t (generalised least squares,
  not only the trained ones), divided by D and square-rooted so it reads as an RMS distance in
  residual standard deviations;
* the **threshold** is conformal: every training trial is scored by the model fitted on the
  others (leave one out, normalisation included), and the threshold at false-alarm level
  ``alpha`` is the ``ceil((n + 1)(1 - alpha))``-th smallest of those held-out scores, so an
  in-distribution window is flagged with probability <= alpha.

Plain numpy + scikit-learn; nothing here knows the ROS graph.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .confidence import check_level, conformal_quantile
from .errors import InsufficientDataError, S2LDataError
from .features import normalisation

#: the share of in-distribution windows allowed to be flagged (1 - the threshold's level)
DEFAULT_FALSE_ALARM = 0.05


def _standardise(F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, scale, active) of training features, the readout's constant-feature rule."""
    mean = F.mean(axis=0)
    scale, active = normalisation(mean, F.std(axis=0), np.abs(F).max(axis=0))
    return mean, scale, active


def _fit_trend(Z: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(location mu, loadings W (k, A), residual precision P) of the trend of features Z on T.

    Least squares ``Z = 1 mu + T W`` on the z-scored training features, Ledoit-Wolf on the
    residuals.
    """
    from sklearn.covariance import LedoitWolf
    X = np.hstack([np.ones((Z.shape[0], 1)), T])
    coef = np.linalg.pinv(X) @ Z
    lw = LedoitWolf(assume_centered=True).fit(Z - X @ coef)
    return coef[0], coef[1:], lw.precision_


def _gls(W: np.ndarray, prec: np.ndarray) -> np.ndarray:
    """(A, k) map of a centred window to its GLS target on the trend: ``P W^T (W P W^T)^+``."""
    PW = prec @ W.T
    return PW @ np.linalg.pinv(W @ PW)


def _scores(Z: np.ndarray, loc: np.ndarray, W: np.ndarray, prec: np.ndarray,
            gls: np.ndarray | None = None) -> np.ndarray:
    """RMS Mahalanobis distance of each row of Z to the nearest point of the trend mu + t W."""
    d = Z - loc
    t = d @ (_gls(W, prec) if gls is None else gls)   # GLS target of each window, (N, k)
    r = d - t @ W
    m2 = np.einsum("ij,jk,ik->i", r, prec, r)
    return np.sqrt(np.maximum(m2, 0.0) / max(Z.shape[1], 1))


@dataclass(frozen=True, eq=False)
class NoveltyModel:
    """The training windows' feature distribution and the held-out scores that set the threshold.

    Attributes:
        mean: (D,) training feature means.
        scale: (D,) training feature std (1 for constant features).
        active: (D,) False for constant features (left out of the distance).
        location: (A,) the trend's intercept mu in the z-scored active features.
        loadings: (k, A) the trend's slope W per target component.
        precision: (A, A) inverse of the residuals' Ledoit-Wolf covariance.
        held_out: (n,) leave-one-out scores of the training trials, sorted.
        false_alarm: the default false-alarm level of :meth:`threshold`.
    """

    mean: np.ndarray
    scale: np.ndarray
    active: np.ndarray
    location: np.ndarray
    loadings: np.ndarray
    precision: np.ndarray
    held_out: np.ndarray
    false_alarm: float = DEFAULT_FALSE_ALARM

    def __post_init__(self) -> None:
        a = np.asarray(self.active, bool)
        na = int(a.sum())
        if not (np.shape(self.mean) == np.shape(self.scale) == a.shape
                and np.shape(self.location) == (na,) and np.ndim(self.loadings) == 2
                and np.shape(self.loadings)[1] == na and np.shape(self.precision) == (na, na)):
            raise S2LDataError("novelty model: mean/scale/active/location/loadings/precision shapes do not match")
        object.__setattr__(self, "held_out", np.sort(np.asarray(self.held_out, np.float64).ravel()))
        gls = _gls(np.asarray(self.loadings, np.float64), np.asarray(self.precision, np.float64))
        object.__setattr__(self, "_gls", gls)   # the per-window projection, computed once
        object.__setattr__(self, "false_alarm", 1.0 - check_level(1.0 - float(self.false_alarm)))

    @classmethod
    def fit(cls, features: Any, targets: Any, false_alarm: float = DEFAULT_FALSE_ALARM) -> NoveltyModel:
        """Fit on the (n, D) summary features of the training windows and their targets.

        Args:
            features: (n, D) xi of every training window (n >= 3).
            targets: (n, k) their target vectors (the readout's training targets).
            false_alarm: the default false-alarm level.

        Returns:
            The model, with the leave-one-out scores of the n training windows.

        Raises:
            InsufficientDataError: fewer than 3 windows.
            S2LDataError: a feature value is not finite.
        """
        F = np.atleast_2d(np.asarray(features, dtype=np.float64))
        T = np.asarray(targets, dtype=np.float64).reshape(F.shape[0], -1)
        n = F.shape[0]
        if n < 3:
            raise InsufficientDataError(f"the out-of-distribution flag needs >= 3 training windows, got {n}")
        if not (np.isfinite(F).all() and np.isfinite(T).all()):
            raise S2LDataError("training features and targets must all be finite")
        held = np.empty(n)
        for i in range(n):
            rest, trest = np.delete(F, i, axis=0), np.delete(T, i, axis=0)
            m, s, a = _standardise(rest)
            held[i] = _scores(((F[i, a] - m[a]) / s[a])[None], *_fit_trend((rest[:, a] - m[a]) / s[a], trest))[0]
        m, s, a = _standardise(F)
        loc, W, prec = _fit_trend((F[:, a] - m[a]) / s[a], T)
        return cls(m, s, a, loc, W, prec, held, false_alarm)

    @property
    def n(self) -> int:
        """The number of training windows."""
        return int(self.held_out.size)

    def score(self, features: Any) -> np.ndarray:
        """RMS Mahalanobis distance of each window's features (N, D) -> (N,); NaN rows give NaN."""
        F = np.atleast_2d(np.asarray(features, dtype=np.float64))
        if F.shape[1] != self.mean.size:
            raise S2LDataError(f"{F.shape[1]} features given, the novelty model has {self.mean.size}")
        a = self.active
        return _scores((F[:, a] - self.mean[a]) / self.scale[a], self.location, self.loadings, self.precision,
                       self._gls)

    def threshold(self, false_alarm: float | None = None) -> float:
        """The score above which a window is out of distribution (``inf``: too few trials)."""
        fa = self.false_alarm if false_alarm is None else 1.0 - check_level(1.0 - float(false_alarm))
        return conformal_quantile(self.held_out, 1.0 - fa)

    def is_ood(self, features: Any, false_alarm: float | None = None) -> np.ndarray:
        """(N,) bool: the window's score is above the threshold (or not finite)."""
        s = self.score(features)
        return ~(s <= self.threshold(false_alarm))


__all__ = ["DEFAULT_FALSE_ALARM", "NoveltyModel"]

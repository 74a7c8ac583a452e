"""Calibrated confidence of a readout's decoding: split-conformal prediction sets (issue 14).

The readout decodes an output ybar to the nearest target. How far a held-out output lies from
its *true* target is the nonconformity score ``s = ||ybar - c_true||``; the validation protocol
of ``s2l-train`` (the paper's balanced LOO, or plain LOO on the bar) tests every training trial
on a readout that did not see it, so it gives one score per trial for free. From those ``n``
scores:

* the **threshold** at level ``1 - alpha`` is the ``ceil((n + 1)(1 - alpha))``-th smallest score
  (``inf`` when that exceeds ``n``: too few trials for the level);
* the **prediction set** of a new output is every candidate whose target lies within the
  threshold: with exchangeable trials it holds the true target with probability >= 1 - alpha
  (split conformal; the LOO scores come from readouts trained on n - 1 trials, the jackknife
  variant, whose guarantee is approximate - the coverage is measured, docs/readout.md);
* the **p-value** of a candidate at distance d is ``(1 + #{s_i >= d}) / (n + 1)``;
* the **confidence** of the decoding is ``1 - p(runner-up)``: the highest level at which the
  prediction set is the nearest target alone (1 with a single candidate). The **credibility**
  ``p(nearest)`` is small when even the nearest target is far from every held-out output.

Plain numpy; nothing here knows the ROS graph.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InsufficientDataError, S2LConfigError, S2LDataError

#: the coverage level of the prediction sets unless one is given
DEFAULT_LEVEL = 0.9


def check_level(level: float) -> float:
    """A coverage level as a float in (0, 1).

    Raises:
        S2LConfigError: not a number strictly between 0 and 1.
    """
    try:
        x = float(level)
    except (TypeError, ValueError):
        raise S2LConfigError(f"a coverage level is a number in (0, 1), got {level!r}") from None
    if not (0.0 < x < 1.0):
        raise S2LConfigError(f"a coverage level is a number in (0, 1), e.g. 0.9; got {level!r}")
    return x


def conformal_quantile(sorted_scores: np.ndarray, level: float) -> float:
    """The finite-sample conformal quantile of held-out scores at ``level``.

    That is the ``ceil((n + 1) level)``-th smallest of the n scores, or ``inf`` when there are
    too few of them for the level (the prediction sets and the OOD threshold both use it).

    Args:
        sorted_scores: (n,) held-out scores, ascending.
        level: the level in (0, 1) (checked by the caller).
    """
    n = int(sorted_scores.size)
    rank = math.ceil((n + 1) * level - 1e-9)
    return float(sorted_scores[rank - 1]) if rank <= n else math.inf


@dataclass(frozen=True, eq=False)
class ConformalCalibration:
    """Held-out nonconformity scores of a readout and the prediction sets they give.

    Attributes:
        scores: (n,) held-out distances of ybar to the true target, sorted ascending.
        level: the default coverage level of :meth:`prediction_set`.
    """

    scores: np.ndarray
    level: float = DEFAULT_LEVEL

    def __post_init__(self) -> None:
        s = np.sort(np.asarray(self.scores, dtype=np.float64).ravel())
        if s.size == 0:
            raise InsufficientDataError("a conformal calibration needs held-out scores; got none")
        if not np.all(np.isfinite(s)) or s[0] < 0:
            raise S2LDataError("conformal scores are distances: finite and >= 0")
        object.__setattr__(self, "scores", s)
        object.__setattr__(self, "level", check_level(self.level))

    @classmethod
    def from_outputs(cls, outputs: Any, true_targets: Any, level: float = DEFAULT_LEVEL) -> ConformalCalibration:
        """Calibration from held-out outputs and the target vectors of their true labels.

        Args:
            outputs: (n, k) held-out readout outputs ybar.
            true_targets: (n, k) the target vector of each trial's true label.
            level: the default coverage level.

        Returns:
            The calibration (scores = row-wise Euclidean distances).

        Raises:
            S2LDataError: the shapes differ or a value is not finite.
        """
        y = np.atleast_2d(np.asarray(outputs, dtype=np.float64))
        c = np.atleast_2d(np.asarray(true_targets, dtype=np.float64))
        if y.shape != c.shape:
            raise S2LDataError(f"outputs {y.shape} and true targets {c.shape} differ in shape")
        return cls(np.sqrt(((y - c) ** 2).sum(axis=1)), level)

    @classmethod
    def from_validation(cls, result: Any, level: float = DEFAULT_LEVEL) -> ConformalCalibration:
        """Calibration from a protocol's held-out outputs (:class:`ValidationResult`).

        Args:
            result: a validation result; every tested trial was held out of its readout.
            level: the default coverage level.

        Returns:
            The calibration on ``result.outputs`` against the scheme's vectors of ``result.labels``.
        """
        targets = result.scheme.targets_for(result.labels)
        return cls.from_outputs(result.outputs, targets, level)

    @property
    def n(self) -> int:
        """The number of held-out scores."""
        return int(self.scores.size)

    def threshold(self, level: float | None = None) -> float:
        """The distance within which a target is in the prediction set at ``level``.

        Returns:
            The ``ceil((n + 1) level)``-th smallest score, or ``inf`` when there are too few
            scores for the level (``n < 1 / (1 - level) - 1``).
        """
        return conformal_quantile(self.scores, self.level if level is None else check_level(level))

    def p_values(self, distances: Any) -> np.ndarray:
        """Conformal p-value of each candidate at the given distances (any shape).

        ``p = (1 + #{s_i >= d}) / (n + 1)``: the share of held-out trials at least as far from
        their true target as this candidate is from the output.
        """
        d = np.asarray(distances, dtype=np.float64)
        ge = self.n - np.searchsorted(self.scores, d, side="left")
        return (1.0 + ge) / (self.n + 1.0)

    def prediction_set(self, distances: Any, level: float | None = None) -> np.ndarray:
        """Which candidates are in the prediction set (bool, the shape of ``distances``)."""
        return np.asarray(distances, dtype=np.float64) <= self.threshold(level)

    def confidence(self, distances: Any) -> np.ndarray:
        """Confidence of the nearest-target decoding: ``1 - p(runner-up)`` per row.

        Args:
            distances: (K,) or (N, K) distances of the output(s) to the candidates.

        Returns:
            A float (one row) or an (N,) array in [0, 1); 1.0 with a single candidate (the
            decoding cannot pick another one).
        """
        d = np.atleast_2d(np.asarray(distances, dtype=np.float64))
        if d.shape[1] < 2:
            out = np.ones(d.shape[0])
        else:
            runner_up = np.partition(d, 1, axis=1)[:, 1]
            out = 1.0 - self.p_values(runner_up)
        return out if np.ndim(distances) > 1 else out[0]

    def credibility(self, distances: Any) -> np.ndarray:
        """``p(nearest)`` per row: small when even the nearest target is unusually far."""
        d = np.atleast_2d(np.asarray(distances, dtype=np.float64))
        out = self.p_values(d.min(axis=1))
        return out if np.ndim(distances) > 1 else out[0]

    def coverage(self, distances: Any, true_index: Sequence[int], level: float | None = None) -> tuple[float, float]:
        """Empirical coverage and mean set size of the sets on labelled test outputs.

        Args:
            distances: (N, K) distances of N test outputs to the K candidates.
            true_index: (N,) the column of each test trial's true label.
            level: the coverage level (default :attr:`level`).

        Returns:
            ``(coverage, mean set size)``.
        """
        d = np.atleast_2d(np.asarray(distances, dtype=np.float64))
        sets = self.prediction_set(d, level)
        idx = np.asarray(true_index, dtype=int)
        return float(sets[np.arange(d.shape[0]), idx].mean()), float(sets.sum(axis=1).mean())


__all__ = ["DEFAULT_LEVEL", "ConformalCalibration", "check_level", "conformal_quantile"]

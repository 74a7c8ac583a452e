"""Several shakes, one decision: the sequencer's re-shake when a decoding is unsure (issue 14).

Each shake k of the same object gives every candidate target c a conformal p-value ``p_k(c)``
(core/confidence.py: the share of held-out trials at least as far from their true target as c
is from the shake's output). The shakes are fused by **summed evidence**, Fisher's combination::

    T(c) = -2 sum_k log p_k(c),    P(c) = chi2_sf(T(c), 2K)

For independent shakes and c the true target, T(c) is chi-squared with 2K degrees of freedom,
so ``P(c)`` is again a p-value for c. The fused label is the candidate with the largest
``P`` (ties, e.g. every far candidate at the floor ``1 / (n + 1)``: the smallest mean squared
distance); its **confidence** is ``1 - P(runner-up)``, the single-shot definition: one shake gives
back its own p-values, label and confidence exactly.

**Stopping rule**: shake again while ``confidence < 1 - error_rate`` and fewer than
``max_shakes`` shakes were made. At one look a wrong label is accepted only when the true
target's combined p-value is below ``error_rate``, which for independent shakes happens with
probability at most ``error_rate``: the threshold follows from the calibration's target error
rate, it is not tuned. Over the rule's up to ``max_shakes`` looks the bound is only
``max_shakes * error_rate`` (a union bound), the last shake's decision is taken whatever its
confidence, and the shakes' p-values share one calibration set - so the rate of wrong accepted
decisions is *measured* (make paper), not guaranteed. A re-shake of the *same grasp* also
shares the grasp's variability (the bridges' zeros, where the fingers hold the container): its
p-values are correlated and the combination overstates the evidence; re-grasping first makes
the shakes independent of each other (docs/readout.md).

Plain numpy/scipy; nothing here knows the ROS graph.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import chi2

from .errors import S2LConfigError, S2LDataError

#: the error rate the default confidence threshold is derived from (threshold 1 - 0.1 = 0.9)
DEFAULT_ERROR_RATE = 0.1


def check_error_rate(error_rate: float) -> float:
    """Validate a target error rate.

    Args:
        error_rate: the largest accepted share of wrong decisions, in (0, 1).

    Returns:
        It as a float.

    Raises:
        S2LConfigError: not in (0, 1).
    """
    x = float(error_rate)
    if not 0.0 < x < 1.0:
        raise S2LConfigError(f"error rate must be in (0, 1), got {error_rate!r} (e.g. 0.1 for at most 10 % wrong)")
    return x


def combine_p_values(p_values: Any) -> np.ndarray:
    """Fisher's combination of the p-values of K shakes, per candidate.

    Args:
        p_values: (K, C) p-values in (0, 1] of C candidates from K shakes (a (C,) row is one shake).

    Returns:
        (C,) combined p-values ``chi2_sf(-2 sum_k log p_k, 2K)``; one shake: the row itself.

    Raises:
        S2LDataError: empty, not finite, or outside (0, 1].
    """
    p = np.atleast_2d(np.asarray(p_values, dtype=np.float64))
    if p.size == 0:
        raise S2LDataError("no p-values to combine: every shake needs one p-value per candidate")
    if not (np.isfinite(p).all() and (p > 0).all() and (p <= 1).all()):
        raise S2LDataError(f"p-values must lie in (0, 1], got {p.min():g} .. {p.max():g}")
    if p.shape[0] == 1:
        return p[0].copy()
    return chi2.sf(-2.0 * np.log(p).sum(axis=0), 2 * p.shape[0])


@dataclass(frozen=True)
class FusedDecision:
    """The decision of several shakes of one object.

    Attributes:
        label: the candidate with the largest combined p-value.
        confidence: ``1 - P(runner-up)`` (1.0 with a single candidate).
        candidates: the candidate labels, in the order of ``p_values``.
        p_values: (C,) the combined p-values.
        shakes: how many shakes were fused.
    """

    label: str
    confidence: float
    candidates: tuple[str, ...]
    p_values: np.ndarray
    shakes: int

    def prediction_set(self, level: float) -> tuple[str, ...]:
        """The candidates whose combined p-value exceeds ``1 - level``."""
        return tuple(c for c, p in zip(self.candidates, self.p_values) if p > 1.0 - level)

    def confident(self, error_rate: float) -> bool:
        """Whether the stopping rule accepts the decision at ``error_rate``."""
        return self.confidence >= 1.0 - check_error_rate(error_rate)


def fuse(candidates: Sequence[str], p_values: Any, distances: Any = None) -> FusedDecision:
    """Fuse the shakes of one object by summed evidence (the module text).

    Args:
        candidates: the C candidate labels (the same for every shake).
        p_values: (K, C) each shake's conformal p-value per candidate.
        distances: optional (K, C) each shake's output-to-target distances, to break ties of the
            combined p-values (the smallest mean squared distance wins); without them the first
            candidate of a tie wins.

    Returns:
        The :class:`FusedDecision`.

    Raises:
        S2LDataError: shapes that do not match the candidates, or invalid p-values.
    """
    cands = tuple(str(c) for c in candidates)
    p = np.atleast_2d(np.asarray(p_values, dtype=np.float64))
    if not cands or p.shape[1] != len(cands):
        raise S2LDataError(f"{p.shape[1]} p-values per shake for {len(cands)} candidates; "
                           "every shake must give one p-value per candidate, in the same order")
    combined = combine_p_values(p)
    if distances is not None:
        d = np.atleast_2d(np.asarray(distances, dtype=np.float64))
        if d.shape != p.shape:
            raise S2LDataError(f"distances of shape {d.shape} for p-values of shape {p.shape}")
        tie = (d ** 2).mean(axis=0)
    else:
        tie = np.arange(len(cands), dtype=np.float64)
    order = np.lexsort((tie, -combined))   # largest combined p first, then the nearest
    best = int(order[0])
    conf = 1.0 if len(cands) < 2 else 1.0 - float(combined[order[1]])
    return FusedDecision(cands[best], conf, cands, combined, int(p.shape[0]))


def decide_by_reshaking(candidates: Sequence[str], shake_p_values: Sequence[Any], error_rate: float,
                        max_shakes: int, shake_distances: Sequence[Any] | None = None) -> FusedDecision:
    """The stopping rule on a sequence of available shakes (offline evaluation, tests).

    Args:
        candidates: the C candidate labels.
        shake_p_values: the shakes' (C,) p-values, in the order they would be made.
        error_rate: the accepted error rate (threshold ``1 - error_rate`` on the confidence).
        max_shakes: the most shakes the rule may use (>= 1; at most ``len(shake_p_values)``).
        shake_distances: optional per shake (C,) distances for the tie-break.

    Returns:
        The decision after the first shake whose fused confidence clears the threshold, or
        after ``max_shakes`` shakes.

    Raises:
        S2LConfigError: max_shakes < 1 or more than the shakes given, or a bad error rate.
    """
    check_error_rate(error_rate)
    n = int(max_shakes)
    if not 1 <= n <= len(shake_p_values):
        raise S2LConfigError(f"max_shakes must be in 1..{len(shake_p_values)} (the shakes given), got {max_shakes}")
    k = 0
    while True:
        k += 1
        dec = fuse(candidates, shake_p_values[:k], None if shake_distances is None else shake_distances[:k])
        if k == n or dec.confident(error_rate):
            return dec


def threshold_of(error_rate: float) -> float:
    """The confidence a decision needs at ``error_rate``: ``1 - error_rate``."""
    return 1.0 - check_error_rate(error_rate)


__all__ = ["DEFAULT_ERROR_RATE", "FusedDecision", "check_error_rate", "combine_p_values",
           "decide_by_reshaking", "fuse", "threshold_of"]

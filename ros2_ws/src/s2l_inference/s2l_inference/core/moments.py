"""The readout's sufficient statistics: exact refits without the raw history (issue 15).

The readout (readout.py) z-scores its features with the training rows' mean and std and solves
the ridge normal equations (or, lambda = 0, their pseudoinverse) on the z-scored, centred
design. Everything that needs from the training rows is held in :class:`Moments`:

    weight   W = sum_i w_i                       (rows: trials for summary, frames for raw)
    mean     mu = sum_i w_i x_i / W              (D,)
    scatter  S = sum_i w_i (x_i - mu)(x_i - mu)^T   (D, D)
    maxabs   max_i |x_i|                         (D,)  the constant-feature rule
    ymean    ybar = sum_i w_i y_i / W            (k,)
    cross    C = sum_i w_i (x_i - mu)(y_i - ybar)^T  (D, k)

From them :meth:`Moments.solve` gives the readout: ``std = sqrt(diag S / W)`` (the population
std), the constant-feature rule, ``R = S_aa / (s s^T) / W`` (the z-scored Gram / W) and
``c = C_a / s / W``; weights ``(R + lambda I)^-1 c`` (lambda = 0: the eigen-pseudoinverse with
the relative cut-off ``GRAM_RTOL``), bias ``ybar``. Two sets of rows combine exactly (Chan's
parallel update of mean and scatter, :meth:`merge`), and a subset is taken out the same way
(:meth:`remove`), so:

* **adding k new trials** to a readout is a rank-k update of its moments and one D x D solve,
  the same weights as refitting on all trials (to rounding; ``tests/core/test_moments.py``)
  - with the normalisation refreshed exactly (the running statistics *are* the refit's);
* **a leave-some-out fold** is the total minus the held-out trials: every fold costs
  O(k D^2 + D^3), so LOO grows linearly with the number of trials (validation.py);
* **forgetting** (drift): :meth:`decay` multiplies W, S and C by gamma in (0, 1] before new rows
  are merged - the weighted refit in which a row added m updates ago weighs gamma^m (the mean
  and the z-scoring follow the weights too; maxabs, for the constant-feature rule only, never
  forgets).

lambda = 0 with fewer rows than features (the summary of a few dozen trials: 96 features) is
the minimum-norm solution in both the pseudoinverse of the design (the paper's literal
``pinv``) and the eigen-pseudoinverse of the Gram, but the Gram squares the condition number:
the two agree to about 1e-6 there, not 1e-9; with lambda > 0, or many more rows than features,
they agree to rounding. So :class:`Readout` refits the summary at lambda = 0 by the SVD of the
design (the paper) and its updates say which solve they used (docs/readout.md, "Updating").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import S2LDataError
from .features import normalisation

#: relative eigenvalue cut-off of the lambda = 0 Gram solve (only exactly/near collinear features)
GRAM_RTOL = 1e-12
#: Moments.remove: a feature keeping at most this share of its scatter is constant in the rest
#: (what is left of an exact cancellation is rounding, a few eps)
REMOVE_RTOL = 1e3 * np.finfo(np.float64).eps


def gram_solve(R: np.ndarray, c: np.ndarray, ridge: float, rtol: float = GRAM_RTOL) -> np.ndarray:
    """``R^+ c`` (ridge 0) or ``(R + ridge I)^-1 c`` for a symmetric PSD ``R``, via eigh.

    At ridge 0 eigenvalues below ``rtol`` times the largest are cut (exactly or nearly collinear
    features).
    """
    if R.shape[0] == 0:
        return np.zeros((0, c.shape[1]))
    lam, V = np.linalg.eigh(R)
    if ridge == 0.0:
        keep = lam > rtol * max(lam[-1], 0.0)
        inv = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    else:
        inv = 1.0 / (np.maximum(lam, 0.0) + ridge)
    return V @ (inv[:, None] * (V.T @ c))


@dataclass(frozen=True, eq=False)
class Moments:
    """The weighted sufficient statistics of a readout's training rows (module text)."""

    weight: float
    mean: np.ndarray      # (D,)
    scatter: np.ndarray   # (D, D)
    maxabs: np.ndarray    # (D,)
    ymean: np.ndarray     # (k,)
    cross: np.ndarray     # (D, k)

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def of_rows(cls, X: np.ndarray, Y: np.ndarray, weights: np.ndarray | None = None) -> Moments:
        """The moments of rows ``X`` (n, D) with targets ``Y`` (n, k), optionally weighted (n,)."""
        X = np.asarray(X, dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64)
        if X.ndim != 2 or Y.ndim != 2 or X.shape[0] != Y.shape[0] or X.shape[0] == 0:
            raise S2LDataError(f"moments need rows (n, D) and targets (n, k) with n >= 1, got {X.shape}, {Y.shape}")
        w = np.ones(X.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
        W = float(w.sum())
        mu = w @ X / W
        ybar = w @ Y / W
        Xc = X - mu
        return cls(W, mu, (w[:, None] * Xc).T @ Xc, np.abs(X).max(axis=0), ybar, (w[:, None] * Xc).T @ (Y - ybar))

    @classmethod
    def of_groups(cls, counts: np.ndarray, means: np.ndarray, scatters: np.ndarray, maxabs: np.ndarray,
                  Y: np.ndarray, weights: np.ndarray | None = None) -> Moments:
        """The moments of groups of rows that share one target each: the raw frames of trials.

        Args:
            counts: (N,) rows per group (a trial's frame count).
            means: (N, D) each group's row mean.
            scatters: (N, D, D) each group's centred scatter.
            maxabs: (N, D) each group's largest |x|.
            Y: (N, k) each group's target (the same for all its rows).
            weights: optional (N,) weight of each group's rows.

        Returns:
            The moments of all the rows (the parallel-axis rule: no cancellation).
        """
        counts = np.asarray(counts, dtype=np.float64)
        gw = None if weights is None else np.asarray(weights, dtype=np.float64)
        w = counts if gw is None else counts * gw
        W = float(w.sum())
        mu = w @ means / W
        ybar = w @ Y / W
        d = means - mu
        within = scatters.sum(axis=0) if gw is None else np.einsum("i,ide->de", gw, scatters)
        S = within + np.einsum("i,id,ie->de", w, d, d)
        C = np.einsum("i,id,ik->dk", w, d, Y - ybar)
        return cls(W, mu, S, np.asarray(maxabs).max(axis=0), ybar, C)

    # -- algebra -----------------------------------------------------------------------------
    def merge(self, other: Moments) -> Moments:
        """The moments of both sets of rows (Chan's parallel update)."""
        self._check_same(other)
        W = self.weight + other.weight
        f = other.weight / W
        dx, dy = other.mean - self.mean, other.ymean - self.ymean
        g = self.weight * other.weight / W
        return Moments(W, self.mean + f * dx, self.scatter + other.scatter + g * np.outer(dx, dx),
                       np.maximum(self.maxabs, other.maxabs), self.ymean + f * dy,
                       self.cross + other.cross + g * np.outer(dx, dy))

    def remove(self, part: Moments, maxabs: np.ndarray) -> Moments:
        """The moments of these rows without ``part`` (a subset of them): the inverse of merge.

        Args:
            part: the moments of the rows taken out.
            maxabs: the largest |x| of the rows that stay (a maximum cannot be taken out).

        Raises:
            S2LDataError: ``part`` weighs as much as all the rows or more.
        """
        self._check_same(part)
        Wa = self.weight - part.weight
        if not Wa > 0:
            raise S2LDataError("cannot take out all the rows (or more): a readout needs rows to fit on")
        mu_a = (self.weight * self.mean - part.weight * part.mean) / Wa
        y_a = (self.weight * self.ymean - part.weight * part.ymean) / Wa
        dx, dy = part.mean - mu_a, part.ymean - y_a
        g = Wa * part.weight / self.weight
        S = self.scatter - part.scatter - g * np.outer(dx, dx)
        C = self.cross - part.cross - g * np.outer(dx, dy)
        # A feature whose whole spread was in the rows taken out is constant in the rest: the
        # subtraction leaves only rounding (~eps of the total scatter), which would read as a
        # tiny std and make the feature active. Such a feature's scatter is exactly 0 instead.
        gone = np.diag(S) <= REMOVE_RTOL * np.diag(self.scatter)
        if gone.any():
            S[gone, :] = 0.0
            S[:, gone] = 0.0
            C[gone, :] = 0.0
        return Moments(Wa, mu_a, S, np.asarray(maxabs, np.float64), y_a, C)

    def decay(self, factor: float) -> Moments:
        """Every row's weight times ``factor`` in (0, 1] (forgetting; the means are unchanged)."""
        f = float(factor)
        if not 0.0 < f <= 1.0:
            raise S2LDataError(f"a forgetting factor must be in (0, 1] (1 = forget nothing), got {factor!r}")
        return Moments(self.weight * f, self.mean, self.scatter * f, self.maxabs, self.ymean, self.cross * f)

    def _check_same(self, other: Moments) -> None:
        if other.mean.shape != self.mean.shape or other.ymean.shape != self.ymean.shape:
            raise S2LDataError(f"moments of {other.mean.size} features / {other.ymean.size} outputs cannot be "
                               f"combined with {self.mean.size} / {self.ymean.size}: another readout's layout?")

    # -- the readout -------------------------------------------------------------------------
    def solve(self, ridge: float, rtol: float = GRAM_RTOL):
        """The readout of these rows, as ``(mean, scale, active, coef)`` (readout.LinearParams).

        The bias is ybar; the weights act on the z-scored active features, 0 on constant ones.
        """
        W = self.weight
        std = np.sqrt(np.maximum(np.diag(self.scatter), 0.0) / W)
        scale, active = normalisation(self.mean, std, self.maxabs)
        a = np.flatnonzero(active)
        sa = scale[a]
        R = self.scatter[np.ix_(a, a)] / np.outer(sa, sa) / W
        c = self.cross[a] / sa[:, None] / W
        coef = np.zeros((1 + self.mean.size, self.ymean.size))
        coef[0] = self.ymean
        coef[1 + a] = gram_solve(R, c, ridge, rtol)
        return self.mean.copy(), scale, active, coef

    # -- storage -----------------------------------------------------------------------------
    def arrays(self) -> dict[str, np.ndarray]:
        """The moments as the model file's ``moments_*`` members."""
        return {"moments_weight": np.array([self.weight], dtype="<f8"), "moments_mean": np.array(self.mean, "<f8"),
                "moments_scatter": np.array(self.scatter, "<f8"), "moments_maxabs": np.array(self.maxabs, "<f8"),
                "moments_ymean": np.array(self.ymean, "<f8"), "moments_cross": np.array(self.cross, "<f8")}

    @classmethod
    def from_arrays(cls, arrays) -> Moments:
        """The inverse of :meth:`arrays`."""
        return cls(float(np.asarray(arrays["moments_weight"])[0]),
                   *(np.asarray(arrays[f"moments_{n}"], dtype=np.float64)
                     for n in ("mean", "scatter", "maxabs", "ymean", "cross")))


__all__ = ["GRAM_RTOL", "Moments", "gram_solve"]

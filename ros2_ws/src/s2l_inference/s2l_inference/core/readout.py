"""The linear readout: z-score, prepend a bias, Moore-Penrose pseudoinverse.

That is the paper's eq. ``eq-readout-training``, optionally ridge-regularised.

Conventions (docs/readout.md has the derivation):

* Features are z-scored with statistics of the *training rows only* (rows are trials for
  ``summary``, frames for ``raw``); std is the population std (ddof=0).
* Constant-feature rule: a feature whose training std is <= ``CONSTANT_RTOL`` times its largest
  training magnitude (exactly 0 for an all-zero column) is "constant". Its scale is set to 1, its
  z-scored value is defined as 0 and its weight is exactly 0 - which is precisely what the
  minimum-norm pseudoinverse solution gives an all-zero column. So no NaN/inf, and a test trial
  whose constant feature differs from training does not move the output.
* ``coef_`` is ``(1 + D, k)``: row 0 is the bias, so ``y = [1, z] @ coef_``; the paper's
  ``(W_out*)^T`` is ``coef_.T``.
* ``ridge`` (lambda >= 0, default 0 = the paper) minimises
  ``(1/n)||Y - [1 Z] C||^2 + lambda ||C[1:]||^2`` (bias unpenalised, n = training rows), so one
  lambda means the same for both representations whatever the number of rows.

``summary`` is fitted literally with ``np.linalg.pinv`` of the (N, 1 + D) design. ``raw`` has
N * T rows (240 000 for 80 trials); it is fitted from per-trial sufficient statistics (frame
count, frame mean, centred scatter), which is exact: the z-scored columns are centred, hence
orthogonal to the bias column, so ``[1 Z]^+ Y = [ybar; Z^+ Y]`` and ``Z^+ Y = (Z^T Z)^+ Z^T Y``
(true for any matrix). ``Z^T Z`` is assembled from the scatters with the parallel-axis rule
(no catastrophic cancellation) and solved by an eigen-decomposition with a relative cut-off of
``GRAM_RTOL`` (only exactly/near collinear features fall below it). The trial output of the raw
readout, the frame average ybar of the paper, equals the readout applied to the trial's mean
frame because the readout is affine - also exact.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg

from ._version import __version__
from .confidence import DEFAULT_LEVEL, ConformalCalibration
from .errors import (
    InsufficientDataError,
    ModelCompatibilityError,
    ModelFileError,
    NotFittedError,
    S2LConfigError,
    S2LDataError,
)
from .features import (
    CONSTANT_RTOL,
    REPRESENTATIONS,
    Prepared,
    StreamLayout,
    describe_channel_mismatch,
    feature_names,
    layout_channels,
    layout_mismatch,
    layout_sample_rate,
    normalisation,
    prepare,
    prepare_one,
    raw_frames,
    segment_lengths,
    summary_features,
)
from .model_file import read_model_file, write_model_file
from .moments import GRAM_RTOL, Moments, gram_solve
from .novelty import DEFAULT_FALSE_ALARM, NoveltyModel
from .state_checks import check_state
from .targets import Decoding, TargetScheme, as_scheme
from .trials import WindowSpec

#: the NoveltyModel fields a model file stores, as its ``novelty_<field>`` members
NOVELTY_ARRAYS = ("mean", "scale", "active", "location", "loadings", "precision", "held_out")
HASH_RECIPE = "s2l-train-sha256-v1"
#: an updated readout's training-data hash: sha256 of the parent's data_sha256 (hex) followed by
#: the added trials' s2l-train-sha256-v1 (hex), so it names the whole history
UPDATE_HASH_RECIPE = "s2l-update-sha256-v1"


# ----------------------------------------------------------------------------------------------
# Numerical kernels shared by Readout.fit and the validation protocols (one implementation).


@dataclass(frozen=True, eq=False)
class LinearParams:
    """A fitted readout: ``y = bias + ((f - mean) / scale) @ weights`` (weights 0 where inactive)."""

    mean: np.ndarray     # (D,)
    scale: np.ndarray    # (D,)
    active: np.ndarray   # (D,) bool, False = constant feature
    coef: np.ndarray     # (1 + D, k)

    def predict(self, f: np.ndarray) -> np.ndarray:
        """Outputs of feature rows ``f`` (N, D) -> (N, k), or of one row (D,) -> (k,)."""
        return self.coef[0] + ((f - self.mean) / self.scale) @ self.coef[1:]


def _finite(predict: Any, f: np.ndarray) -> np.ndarray:
    """``predict(f)``, refused when an output overflowed: never an estimate of inf or NaN."""
    with np.errstate(over="ignore", invalid="ignore"):
        y = predict(f)
    if not np.isfinite(y).all():
        raise S2LDataError("the readout's output is not finite (it overflowed: the model's weights or "
                           "the trial's values are far out of range); check the model file and the input")
    return y


def check_ridge(ridge: float) -> float:
    """The ridge strength as a float, checked (the readout and the validation protocols share it).

    Args:
        ridge: lambda >= 0; 0 is the paper's plain pseudoinverse.

    Returns:
        ``float(ridge)``.

    Raises:
        S2LConfigError: not a finite number >= 0.
    """
    r = float(ridge)
    if not (np.isfinite(r) and r >= 0):
        raise S2LConfigError(f"ridge must be a finite number >= 0 (0 = the paper's OLS), got {ridge!r}")
    return r


def pinv_rcond(shape: tuple[int, int]) -> float:
    """Relative singular-value cut-off of the pseudoinverse: ``max(M, N) * eps``.

    That is MATLAB's ``pinv`` default and numpy's ``rtol=None``; numpy's legacy 1e-15 is too
    close to the rounding level of exactly collinear columns such as xi's drift = late mean -
    early mean.
    """
    return max(shape) * np.finfo(np.float64).eps


def pinv_solve(A: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """``A^+ @ Y`` through one SVD.

    LAPACK ``gesvd`` rather than numpy's ``gesdd``: same pseudoinverse, but on this shared 2-core
    machine multi-threaded OpenBLAS ``gesdd`` calls stall intermittently for ~100 ms even for a
    76 x 97 matrix, which would dominate a 20-fold LOO.
    """
    try:
        U, s, Vt = scipy.linalg.svd(A, full_matrices=False, lapack_driver="gesvd", check_finite=False)
    except (np.linalg.LinAlgError, ValueError):  # gesvd did not converge: fall back to gesdd
        return np.linalg.pinv(A, rcond=pinv_rcond(A.shape)) @ Y
    if s.size == 0 or s[0] == 0.0:
        return np.zeros((A.shape[1], Y.shape[1]))
    keep = s > pinv_rcond(A.shape) * s[0]
    return Vt[keep].T @ ((U[:, keep].T @ Y) / s[keep][:, None])


def fit_design(F: np.ndarray, Y: np.ndarray, ridge: float = 0.0) -> LinearParams:
    """Fit on a per-row feature matrix ``F`` (n, D) and targets ``Y`` (n, k): the paper's eq.

    With ``ridge == 0`` this is literally ``pinv([1, Z]) @ Y`` (the minimum-norm least-squares
    solution when D + 1 > n).
    """
    n, d = F.shape
    mean = F.mean(axis=0)
    std = F.std(axis=0)
    scale, active = normalisation(mean, std, np.abs(F).max(axis=0))
    Z = (F[:, active] - mean[active]) / scale[active]
    coef = np.zeros((1 + d, Y.shape[1]))
    rows = np.concatenate([[0], 1 + np.flatnonzero(active)])
    if ridge == 0.0:
        A = np.hstack([np.ones((n, 1)), Z])
        coef[rows] = pinv_solve(A, Y)
    else:
        ybar = Y.mean(axis=0)
        W = np.linalg.solve(Z.T @ Z / n + ridge * np.eye(Z.shape[1]), Z.T @ (Y - ybar) / n)
        coef[rows[1:]] = W
        coef[0] = ybar - Z.mean(axis=0) @ W
    return LinearParams(mean, scale, active, coef)


@dataclass(frozen=True, eq=False)
class RawStats:
    """Per-trial sufficient statistics of raw frames (computed once, reused by every fold)."""

    n: np.ndarray        # (N,) frame counts
    mean: np.ndarray     # (N, D) frame means
    scatter: np.ndarray  # (N, D, D) centred scatter sum_t (x_t - mean)(x_t - mean)^T
    maxabs: np.ndarray   # (N, D) largest |x| per feature

    def take(self, idx: np.ndarray) -> RawStats:
        """The statistics of the trials ``idx`` (a fold's training trials)."""
        return RawStats(self.n[idx], self.mean[idx], self.scatter[idx], self.maxabs[idx])


def raw_stats(frames: Sequence[np.ndarray]) -> RawStats:
    """The sufficient statistics of each trial's raw frames (T_i, D)."""
    shapes = {f.shape for f in frames}
    if len(shapes) == 1:  # one batched pass for equal-length windows (the usual case)
        X = np.stack(frames)
        mu = X.mean(axis=1)
        Xc = X - mu[:, None, :]
        S = np.matmul(Xc.transpose(0, 2, 1), Xc)
        return RawStats(np.full(len(frames), X.shape[1], dtype=np.int64), mu, S, np.abs(X).max(axis=1))
    n, mus, Ss, mx = [], [], [], []
    for f in frames:
        mu = f.mean(axis=0)
        fc = f - mu
        n.append(f.shape[0])
        mus.append(mu)
        Ss.append(fc.T @ fc)
        mx.append(np.abs(f).max(axis=0))
    return RawStats(np.array(n, dtype=np.int64), np.array(mus), np.array(Ss), np.array(mx))


def fit_raw_stats(st: RawStats, Y: np.ndarray, ridge: float = 0.0) -> LinearParams:
    """Exact raw-frame readout from per-trial statistics; ``Y`` is (N, k), one row per trial."""
    return LinearParams(*raw_moments(st, Y).solve(ridge))


def raw_moments(st: RawStats, Y: np.ndarray) -> Moments:
    """The moments of the raw frames of trials (their per-trial statistics and targets)."""
    return Moments.of_groups(st.n, st.mean, st.scatter, st.maxabs, Y)


# ----------------------------------------------------------------------------------------------


def training_data_hash(trials: Sequence[Any], targets: Any) -> str:
    """SHA-256 of the training inputs (recipe ``s2l-train-sha256-v1``).

    For every trial in order and every stream in order: the shape as two little-endian int64,
    then the samples as C-ordered little-endian float64; finally the targets the same way.
    """
    h = hashlib.sha256()
    for p in prepare(trials):
        for a in p.arrays:
            h.update(np.asarray(a.shape, dtype="<i8").tobytes())
            h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    y = np.atleast_2d(np.asarray(targets, dtype="<f8"))
    h.update(np.asarray(y.shape, dtype="<i8").tobytes())
    h.update(np.ascontiguousarray(y).tobytes())
    return h.hexdigest()


def as_targets(targets: Any, n: int) -> np.ndarray:
    try:
        Y = np.asarray(targets, dtype=np.float64)
    except (TypeError, ValueError):
        raise S2LDataError("targets must be a numeric (N, k) array; for labels use fit_labels()") from None
    if Y.ndim == 1:
        Y = Y[:, None]
    if Y.ndim != 2 or Y.shape[0] != n or Y.shape[1] == 0:
        raise S2LDataError(f"targets must have shape ({n}, k) - one target vector per trial - got {Y.shape}")
    if not np.isfinite(Y).all():
        raise S2LDataError("targets contain NaN/inf; every trial needs a finite target vector")
    return Y


@dataclass(frozen=True)
class Assessment:
    """How far to trust one decoding (a calibrated readout; NaN / empty when not calibrated).

    Attributes:
        confidence: ``1 - p(runner-up)``, the highest level at which the prediction set is the
            decoded target alone (core/confidence.py).
        credibility: ``p(nearest)``: small when even the nearest target is unusually far.
        level: the coverage level of ``prediction_set``.
        prediction_set: the candidates within the conformal threshold (may be empty).
        ood_score: the window's novelty score (RMS Mahalanobis distance, core/novelty.py).
        ood_threshold: the score above which the window is out of distribution.
        ood: the window is out of distribution (score above the threshold, or not finite).
        p_values: the conformal p-value of each candidate, in the order of the distances (what
            a re-shake fuses, core/reshake.py).
    """

    confidence: float = float("nan")
    credibility: float = float("nan")
    level: float = float("nan")
    prediction_set: tuple[str, ...] = ()
    ood_score: float = float("nan")
    ood_threshold: float = float("nan")
    ood: bool = False
    p_values: tuple[float, ...] = ()

    @property
    def calibrated(self) -> bool:
        """Whether the readout had a calibration to assess with."""
        return self.level == self.level   # not NaN


class Readout:
    """Linear readout over the ``summary`` (xi) or ``raw`` (frame) representation.

    >>> ro = Readout("summary").fit(trials, targets)      # trials: list of (T, C) arrays / Trials
    >>> y = ro.predict(new_trials)                         # (N, k)
    >>> ro.save("readout.npz"); ro2 = Readout.load("readout.npz", channels=names, sample_rate=fs)
    """

    def __init__(self, representation: str = "summary", ridge: float = 0.0,
                 early: float = 0.35, late: float = 0.35) -> None:
        if representation not in REPRESENTATIONS:
            raise S2LConfigError(f"representation must be one of {REPRESENTATIONS}, got {representation!r}")
        self.representation = representation
        self.ridge = check_ridge(ridge)
        segment_lengths(1000, early, late)  # validates the fractions
        self.early = float(early)
        self.late = float(late)
        self._params: LinearParams | None = None
        self.layout: tuple[StreamLayout, ...] = ()
        self.n_frames: tuple[int, ...] | None = None
        self.window: WindowSpec | None = None
        self.scheme: TargetScheme | None = None
        self.train_targets: np.ndarray | None = None
        self.train_trial_ids: list[str] = []
        self.train_data_sha256: str = ""
        self.created_utc: str = ""
        self.library_version: str = __version__
        self.metadata: dict[str, Any] = {}   # the JSON metadata after Readout.load
        #: conformal calibration and novelty model from training (:meth:`calibrate`), or None
        self.calibration: ConformalCalibration | None = None
        self.novelty: NoveltyModel | None = None
        self.calibration_protocol: str = ""
        #: the training rows' sufficient statistics (core/moments.py): what :meth:`update` adds
        #: trials to; None for a readout loaded from a model file of format < 4
        self.moments: Moments | None = None
        #: one record per update since the first fit (:meth:`update`): parent, added trials
        self.lineage: list[dict[str, Any]] = []

    # -- fitting ---------------------------------------------------------------------------

    def fit(self, trials: Sequence[Any], targets: Any, *, trial_ids: Sequence[str] | None = None,
            scheme: Any | None = None, window: WindowSpec | None = None) -> Readout:
        """Fit on ``trials`` and ``targets`` (N, k); returns the readout itself.

        ``trials`` is a list of (T, C) arrays, :class:`Trial` s, or tuples of Trials for fused
        streams. ``scheme`` (optional) is stored for decoding.
        """
        prep = prepare(trials, what="training trials")
        n = len(prep)
        if n < 2:
            raise InsufficientDataError(
                f"a readout needs at least 2 training trials, got {n}; collect more trials")
        Y = as_targets(targets, n)
        if scheme is not None:
            scheme = as_scheme(scheme)
            if scheme.dim != Y.shape[1]:
                raise S2LConfigError(f"scheme '{scheme.name}' has {scheme.dim}-D targets but targets are "
                                     f"{Y.shape[1]}-D")
        self._params = self._fit_prepared(prep, Y)
        self.calibration = self.novelty = None   # a calibration belongs to the fit it measured
        self.calibration_protocol = ""
        self.layout = prep[0].layout
        lengths = {p.n_frames for p in prep}
        self.n_frames = lengths.pop() if len(lengths) == 1 else None
        windows = {p.window for p in prep}
        self.window = window if window is not None else (windows.pop() if len(windows) == 1 else None)
        self.scheme = scheme
        self.train_targets = Y.copy()
        if trial_ids is not None:
            if len(trial_ids) != n:
                raise S2LDataError(f"{len(trial_ids)} trial ids for {n} trials")
            ids = [str(t) for t in trial_ids]
        else:
            ids = [p.trial_id or f"#{i}" for i, p in enumerate(prep)]
        self.train_trial_ids = ids
        self.train_data_sha256 = training_data_hash(prep, Y)
        self.created_utc = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        self.library_version = __version__
        return self

    def fit_labels(self, trials: Sequence[Any], labels: Sequence[Any] | None, targets_by_label: Any,
                   **kw: Any) -> Readout:
        """Fit from class labels; ``labels=None`` takes each Trial's ``label``."""
        scheme = as_scheme(targets_by_label)
        prep = prepare(trials, what="training trials")
        labels = [p.label for p in prep] if labels is None else list(labels)
        if len(labels) != len(prep):
            raise S2LDataError(f"{len(labels)} labels for {len(prep)} trials")
        return self.fit(prep, scheme.targets_for(labels), scheme=scheme, **kw)

    def _fit_prepared(self, prep: Sequence[Prepared], Y: np.ndarray) -> LinearParams:
        """The fit's parameters; sets :attr:`moments` and starts a new lineage."""
        self.moments, self.lineage = self._moments_of(prep, Y), []
        if self.representation == "summary":   # the paper's pinv of the design (ridge 0), literally
            return fit_design(summary_features(prep, self.early, self.late), Y, self.ridge)
        return LinearParams(*self.moments.solve(self.ridge))

    def _moments_of(self, prep: Sequence[Prepared], Y: np.ndarray) -> Moments:
        if self.representation == "summary":
            return Moments.of_rows(summary_features(prep, self.early, self.late), Y)
        return raw_moments(raw_stats([raw_frames(p) for p in prep]), Y)

    # -- updating (issue 15) ---------------------------------------------------------------

    def update(self, trials: Sequence[Any], targets: Any, *, trial_ids: Sequence[str] | None = None,
               forgetting: float = 1.0) -> Readout:
        """A new readout: this one's training trials plus ``trials``, without their raw history.

        The training rows' moments (core/moments.py) get the new trials' (after multiplying the
        old ones' weight by ``forgetting``), and the readout is solved from them: the weights,
        the z-scoring and the constant-feature rule of a refit on all the trials (weighted by
        ``forgetting`` per update), to rounding; a summary readout with ridge 0 is then solved
        through the Gram (its refit is the pseudoinverse of the design: both the minimum-norm
        solution, equal to ~1e-6 with fewer trials than features; docs/readout.md, "Updating").
        A calibrated readout keeps its out-of-distribution model and adds the new trials'
        prequential scores (the distance of this readout's output to their true target, before
        they are added) to its conformal scores. This readout is not changed.

        Args:
            trials: the new labelled trials, of this readout's streams and window length.
            targets: (k_new, n_outputs) their target vectors.
            trial_ids: their ids (default: each Trial's id, or ``#<n>``).
            forgetting: in (0, 1]; 1 = the exact refit on every trial so far.

        Returns:
            The updated readout (its :attr:`lineage` records this update).

        Raises:
            S2LConfigError: the readout has no moments (a model file of format < 4).
            NotFittedError: the readout is not fitted.
            ModelCompatibilityError: trials of other streams or another window length.
            S2LDataError: no trials, wrong targets, a bad forgetting factor.
        """
        params = self.params
        if self.moments is None:
            raise S2LConfigError("this readout has no training statistics to update (a model file of format < 4, "
                                 "written before updates existed); refit it with s2l-train on its bags once, "
                                 "then it can be updated")
        prep = prepare(trials, what="new trials")
        if not prep:
            raise S2LDataError("no new trials to add; give at least one labelled trial")
        for i, p in enumerate(prep):
            self._check_input(p, i, True)
        Y = as_targets(targets, len(prep))
        if Y.shape[1] != self.n_outputs:
            raise S2LDataError(f"the new targets are {Y.shape[1]}-D, the readout's outputs {self.n_outputs}-D")
        before = _finite(params.predict, self._features_prepared(prep))   # prequential: not yet seen
        total = self.moments.decay(forgetting).merge(self._moments_of(prep, Y))
        ids = ([str(t) for t in trial_ids] if trial_ids is not None else
               [p.trial_id or f"#{len(self.train_trial_ids) + i}" for i, p in enumerate(prep)])
        if len(ids) != len(prep):
            raise S2LDataError(f"{len(ids)} trial ids for {len(prep)} trials")
        ro = Readout(self.representation, ridge=self.ridge, early=self.early, late=self.late)
        ro._params = LinearParams(*total.solve(self.ridge))
        ro.moments = total
        ro.layout, ro.n_frames, ro.window, ro.scheme = self.layout, self.n_frames, self.window, self.scheme
        ro.train_targets = np.vstack([self.train_targets, Y])
        ro.train_trial_ids = list(self.train_trial_ids) + ids
        added = training_data_hash(prep, Y)
        ro.train_data_sha256 = hashlib.sha256((self.train_data_sha256 + added).encode("ascii")).hexdigest()
        ro.created_utc = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        if self.is_calibrated:
            fresh = np.sqrt(((before - Y) ** 2).sum(axis=1))
            ro.calibration = ConformalCalibration(np.sort(np.concatenate([self.calibration.scores, fresh])),
                                                  self.calibration.level)
            ro.novelty = self.novelty
            proto = self.calibration_protocol
            ro.calibration_protocol = proto if proto.endswith(" + prequential") else f"{proto} + prequential"
        ro.lineage = list(self.lineage) + [{
            "parent_model_sha256": self.metadata.get("model_sha256"),
            "parent_train_data_sha256": self.train_data_sha256,
            "parent_n_trials": len(self.train_trial_ids),
            "added_trial_ids": ids,
            "added_data_sha256": added,
            "forgetting": float(forgetting),
            "created_utc": ro.created_utc,
        }]
        return ro

    def update_labels(self, trials: Sequence[Any], labels: Sequence[Any] | None = None, **kw: Any) -> Readout:
        """:meth:`update` from class labels of the readout's scheme (``None``: each Trial's label)."""
        if self.scheme is None:
            raise S2LConfigError("this readout has no target scheme; update it with target vectors (update())")
        prep = prepare(trials, what="new trials")
        labels = [p.label for p in prep] if labels is None else list(labels)
        if len(labels) != len(prep):
            raise S2LDataError(f"{len(labels)} labels for {len(prep)} trials")
        return self.update(prep, self.scheme.targets_for(labels), **kw)

    def calibrate(self, trials: Sequence[Any], result: Any, *, level: float = DEFAULT_LEVEL,
                  false_alarm: float = DEFAULT_FALSE_ALARM) -> Readout:
        """Attach the confidence calibration and the out-of-distribution model.

        Args:
            trials: the training trials (their summary features set the novelty model).
            result: the validation protocol's :class:`ValidationResult` on them: its held-out
                outputs give the conformal scores (docs/readout.md, "Confidence").
            level: the coverage level of the prediction sets.
            false_alarm: the share of in-distribution windows the OOD flag may flag.

        Returns:
            The readout itself.

        Raises:
            S2LConfigError: the result's targets do not match the readout's outputs.
        """
        _ = self.params
        if result.outputs.shape[1] != self.n_outputs:
            raise S2LConfigError(f"the validation result has {result.outputs.shape[1]}-D outputs, the readout "
                                 f"{self.n_outputs}-D; calibrate with the protocol run on this readout's data")
        self.calibration = ConformalCalibration.from_validation(result, level)
        F = self.summary_of(trials, check_length=False)
        if F.shape[0] != self.train_targets.shape[0]:
            raise S2LDataError(f"calibrate with the {self.train_targets.shape[0]} training trials, got {F.shape[0]}")
        self.novelty = NoveltyModel.fit(F, self.train_targets, false_alarm)
        self.calibration_protocol = str(result.protocol)
        return self

    @property
    def is_calibrated(self) -> bool:
        """Whether the readout carries a confidence calibration and an OOD model (:meth:`calibrate`)."""
        return self.calibration is not None and self.novelty is not None

    def summary_of(self, trials: Sequence[Any], *, check_length: bool = True) -> np.ndarray:
        """(N, 8 C) dynamic summary xi of trials of this readout's streams.

        Whatever the readout's representation: these are the out-of-distribution model's features.
        """
        _ = self.params
        prep = prepare(trials, what="trials")
        for i, p in enumerate(prep):
            self._check_input(p, i, check_length)
        return summary_features(prep, self.early, self.late)

    def assess(self, trial: Any, distances: Any, candidates: Sequence[str]) -> Assessment:
        """How far to trust the decoding of one trial (an uncalibrated readout: NaN fields).

        Args:
            trial: the window that was decoded.
            distances: (K,) distance of its output to each candidate.
            candidates: the K candidate labels, in the order of ``distances``.

        Returns:
            The :class:`Assessment`.
        """
        if not self.is_calibrated:
            return Assessment()
        return self._assess(self.summary_of([trial], check_length=False)[0], distances, candidates)

    def _assess(self, xi: np.ndarray, distances: Any, candidates: Sequence[str]) -> Assessment:
        d = np.asarray(distances, dtype=np.float64).ravel()
        cal = self.calibration
        inside = cal.prediction_set(d)
        score = float(self.novelty.score(xi[None])[0])
        thr = self.novelty.threshold()
        return Assessment(confidence=float(cal.confidence(d)), credibility=float(cal.credibility(d)),
                          level=cal.level, prediction_set=tuple(c for c, ok in zip(candidates, inside) if ok),
                          ood_score=score, ood_threshold=thr, ood=not (score <= thr),
                          p_values=tuple(float(p) for p in cal.p_values(d)))

    def estimate_one(self, trial: Any, candidates: TargetScheme) -> tuple[np.ndarray, Decoding, Assessment]:
        """Output, decoding among ``candidates`` and assessment of one window: the live path.

        The window's dynamic summary is computed once, for the readout (summary) and for the
        out-of-distribution score.

        Args:
            trial: the window (a Trial or an array; a tuple of Trials for fused streams).
            candidates: the target scheme to decode with (the readout's, restricted).

        Returns:
            ``(ybar (k,), Decoding, Assessment)``.

        Raises:
            ModelCompatibilityError: the window does not match the readout.
            S2LDataError: the output is not finite.
        """
        params = self.params
        p = prepare_one(trial)
        self._check_input(p, 0, True)
        calibrated = self.is_calibrated
        xi = summary_features([p], self.early, self.late) if calibrated or self.representation == "summary" else None
        F = xi if self.representation == "summary" else self._features_prepared([p])
        y = _finite(params.predict, F)[0]
        dec = candidates.decode(y)
        a = self._assess(xi[0], dec.distances[0], dec.candidates) if calibrated else Assessment()
        return y, dec, a

    # -- prediction ------------------------------------------------------------------------

    @property
    def is_fitted(self) -> bool:
        """Whether the readout has been fitted or loaded."""
        return self._params is not None

    @property
    def params(self) -> LinearParams:
        """The fitted parameters; NotFittedError before fit() or load()."""
        if self._params is None:
            raise NotFittedError("this Readout is not fitted; call fit() or Readout.load() first")
        return self._params

    @property
    def coef_(self) -> np.ndarray:
        """(1 + D, k): row 0 is the bias, the rest the weights of the z-scored features."""
        return self.params.coef

    @property
    def bias_(self) -> np.ndarray:
        """(k,): the bias, ``coef_[0]``."""
        return self.params.coef[0]

    @property
    def weights_(self) -> np.ndarray:
        """(D, k): the weights, ``coef_[1:]``."""
        return self.params.coef[1:]

    @property
    def n_features(self) -> int:
        """D, the number of features."""
        return int(self.params.mean.size)

    @property
    def n_outputs(self) -> int:
        """k, the dimension of the outputs (the targets)."""
        return int(self.params.coef.shape[1])

    @property
    def channels(self) -> list[str] | None:
        """The trained channel names ("<sensing>/<channel>" for several streams); None if unknown."""
        return layout_channels(self.layout)

    @property
    def sample_rate(self) -> float | None:
        """The trained sample rate (several streams: the slowest); None if unknown."""
        return layout_sample_rate(self.layout)

    @property
    def feature_names(self) -> list[str]:
        """The D feature names (:func:`feature_names`)."""
        return feature_names(self.layout, self.representation)

    def _check_input(self, p: Prepared, i: int, check_length: bool) -> None:
        msg = layout_mismatch(self.layout, p.layout)
        if msg:
            raise ModelCompatibilityError(f"trial {i} does not match the readout: {msg}")
        if check_length and self.n_frames is not None and p.n_frames != self.n_frames:
            w = f" ({self.window.window_s:g} s windows)" if self.window else ""
            raise ModelCompatibilityError(
                f"trial {i} has {p.n_frames} frames per stream, the readout was trained on "
                f"{self.n_frames}{w}; window the trial like the training data, or pass "
                "check_length=False if the difference is intended")

    def features(self, trials: Sequence[Any], *, check_length: bool = True) -> np.ndarray:
        """Per-trial feature rows the readout is applied to: xi, or the mean raw frame."""
        _ = self.params  # NotFittedError before fit()
        prep = prepare(trials, what="trials")
        for i, p in enumerate(prep):
            self._check_input(p, i, check_length)
        return self._features_prepared(prep)

    def _features_prepared(self, prep: Sequence[Prepared]) -> np.ndarray:
        if self.representation == "summary":
            return summary_features(prep, self.early, self.late)
        return np.array([raw_frames(p).mean(axis=0) for p in prep])

    def predict(self, trials: Sequence[Any], *, check_length: bool = True) -> np.ndarray:
        """Trial outputs ybar, shape (N, k).

        Raises:
            S2LDataError: an output is not finite (weights or values far out of range).
        """
        F = self.features(trials, check_length=check_length)
        return _finite(self.params.predict, F)

    def predict_one(self, trial: Any, *, check_length: bool = True) -> np.ndarray:
        """Output of one trial, shape (k,) - the live-node path (no list building).

        Raises:
            S2LDataError: an output is not finite (weights or values far out of range).
        """
        params = self.params
        p = prepare_one(trial)
        self._check_input(p, 0, check_length)
        return _finite(params.predict, self._features_prepared([p]))[0]

    def decode(self, outputs: Any, candidates: Sequence[Any] | None = None) -> Decoding:
        """Nearest-target decoding of ``outputs`` with the stored scheme."""
        if self.scheme is None:
            raise S2LConfigError("this readout has no target scheme; fit it with scheme=... or fit_labels()")
        return self.scheme.decode(outputs, candidates)

    def predict_labels(self, trials: Sequence[Any], candidates: Sequence[Any] | None = None,
                       **kw: Any) -> Decoding:
        """:meth:`predict`, then :meth:`decode` among ``candidates`` (default: every label)."""
        return self.decode(self.predict(trials, **kw), candidates)

    # -- compatibility & files --------------------------------------------------------------

    def check_compatible(self, channels: Sequence[str] | None = None,
                         sample_rate: float | Sequence[float] | None = None,
                         n_channels: int | None = None) -> None:
        """Raise :class:`ModelCompatibilityError` naming every mismatch with a stream."""
        _ = self.params  # NotFittedError before fit()
        problems = []
        mine = self.channels
        total = sum(s.n_channels for s in self.layout)
        if channels is not None:
            channels = [str(c) for c in channels]
            if mine is not None:
                m = describe_channel_mismatch(mine, channels)
                if m:
                    problems.append(m)
            elif len(channels) != total:
                problems.append(f"{total} channels expected, got {len(channels)}")
        if n_channels is not None and int(n_channels) != total:
            problems.append(f"{total} channels expected, got {int(n_channels)}")
        if sample_rate is not None:
            got = [float(r) for r in np.atleast_1d(sample_rate)]
            want = [s.sample_rate for s in self.layout]
            if len(got) == 1 and len(want) > 1:
                problems.append(f"the readout fuses {len(want)} streams; give one sample rate per stream")
            elif len(got) != len(want):
                problems.append(f"{len(want)} sample rates expected, got {len(got)}")
            else:
                for i, (w, g) in enumerate(zip(want, got)):
                    if w is not None and not np.isclose(w, g, rtol=1e-9, atol=0.0):
                        tag = f" (stream {i})" if len(want) > 1 else ""
                        problems.append(f"trained at {w:g} Hz{tag}, stream is at {g:g} Hz; "
                                        "resample the stream or retrain at its rate")
        if problems:
            raise ModelCompatibilityError("readout does not match the stream: " + " | ".join(problems))

    # -- state export / import ---------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        """The fitted readout as plain data, the inverse of :meth:`from_state`.

        Returns:
            ``{"arrays": {name: ndarray}, "metadata": {...}}``: ``arrays`` holds the numbers
            (the model file's members, :data:`.model_file.ARRAYS`: weights, normalisation,
            constant-feature mask, training targets and the scheme's target vectors, zero rows
            without a scheme), ``metadata`` only JSON values (representation, ridge, segment
            fractions, window, stream layout, frame counts, feature names, target labels, the
            training record, library version). Copies: changing them leaves the readout as it is.
            The model file stores exactly this.

        Raises:
            NotFittedError: the readout has not been fitted or loaded.
        """
        if self._params is None:
            raise NotFittedError("an unfitted Readout has no state to save or export; call fit() first")
        p = self._params
        k = p.coef.shape[1]
        arrays: dict[str, np.ndarray] = {
            "coef": np.array(p.coef, dtype="<f8"),
            "mean": np.array(p.mean, dtype="<f8"),
            "scale": np.array(p.scale, dtype="<f8"),
            "active": np.array(p.active, dtype=bool),
            "train_targets": np.array(self.train_targets, dtype="<f8"),
            "target_vectors": (np.array(self.scheme.vectors, dtype="<f8") if self.scheme is not None
                               else np.zeros((0, k), dtype="<f8")),
        }
        calibration = None
        if self.is_calibrated:
            nv = self.novelty
            arrays["conformal_scores"] = np.array(self.calibration.scores, dtype="<f8")
            arrays.update({f"novelty_{n}": np.array(getattr(nv, n), dtype=bool if n == "active" else "<f8")
                           for n in NOVELTY_ARRAYS})
            calibration = {"level": self.calibration.level, "false_alarm": nv.false_alarm,
                           "protocol": self.calibration_protocol or "unknown",
                           "n_scores": self.calibration.n}
        if self.moments is not None:
            arrays.update(self.moments.arrays())
        metadata = {
            "library_version": self.library_version,
            "created_utc": self.created_utc,
            "representation": self.representation,
            "ridge": self.ridge,
            "early": self.early,
            "late": self.late,
            "window": self.window.to_dict() if self.window is not None else None,
            "streams": [s.to_dict() for s in self.layout],
            "channels": self.channels,
            "sample_rate": self.sample_rate,
            "n_frames": list(self.n_frames) if self.n_frames is not None else None,
            "n_features": int(p.mean.size),
            "n_outputs": int(k),
            "feature_names": self.feature_names,
            "targets": ({"name": self.scheme.name, "labels": list(self.scheme.labels)}
                        if self.scheme is not None else None),
            "train": {
                "n_trials": int(self.train_targets.shape[0]),
                "trial_ids": list(self.train_trial_ids),
                "data_sha256": self.train_data_sha256,
                "hash_recipe": UPDATE_HASH_RECIPE if self.lineage else HASH_RECIPE,
            },
            "calibration": calibration,
            "moments": ({"rows": "trials" if self.representation == "summary" else "frames"}
                        if self.moments is not None else None),
            "lineage": [dict(u) for u in self.lineage],
        }
        return {"arrays": arrays, "metadata": metadata}

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> Readout:
        """A fitted readout from :meth:`state`'s output (or a model file's arrays and metadata).

        Every metadata field and array is checked first (``state_checks.check_state``: types,
        ranges, the stream layout against the channel names and the feature count, the targets
        against their labels, the training record against the trial ids), so an inconsistent
        state never gives a readout that predicts garbage or fails in ``predict``. Keys the
        readout does not use (a model file's format and checksums) are kept in :attr:`metadata`.

        Args:
            state: ``{"arrays": {name: array}, "metadata": {...}}`` as :meth:`state` returns it.

        Returns:
            A new fitted :class:`Readout`; its ``metadata`` is a copy of ``state["metadata"]``.

        Raises:
            S2LDataError: a field is missing, out of range or inconsistent; the message names it.
        """
        try:
            arrays, meta = state["arrays"], state["metadata"]
        except (KeyError, TypeError):
            raise S2LDataError('a readout state is {"arrays": {...}, "metadata": {...}} '
                               "(Readout.state())") from None
        check_state(arrays, meta)
        ro = cls(meta["representation"], ridge=meta["ridge"], early=meta["early"], late=meta["late"])
        coef, mean, scale, active = (np.asarray(arrays[n]) for n in ("coef", "mean", "scale", "active"))
        ro._params = LinearParams(mean.astype(np.float64), scale.astype(np.float64), active.copy(),
                                  coef.astype(np.float64))
        ro.layout = tuple(StreamLayout.from_dict(s) for s in meta["streams"])
        ro.n_frames = tuple(meta["n_frames"]) if meta["n_frames"] is not None else None
        ro.window = WindowSpec.from_dict(meta["window"]) if meta["window"] is not None else None
        tg = meta["targets"]
        ro.scheme = (TargetScheme(tg["name"], tuple(tg["labels"]),
                                  np.asarray(arrays["target_vectors"]).astype(np.float64)) if tg else None)
        ro.train_targets = np.asarray(arrays["train_targets"]).astype(np.float64)
        tr = meta["train"]
        ro.train_trial_ids = list(tr["trial_ids"])
        ro.train_data_sha256 = tr["data_sha256"]
        ro.created_utc = meta["created_utc"]
        ro.library_version = meta["library_version"]
        cal = meta.get("calibration")
        if cal is not None:
            ro.calibration = ConformalCalibration(np.asarray(arrays["conformal_scores"], np.float64), cal["level"])
            ro.novelty = NoveltyModel(**{n: np.asarray(arrays[f"novelty_{n}"]) for n in NOVELTY_ARRAYS},
                                      false_alarm=cal["false_alarm"])
            ro.calibration_protocol = cal["protocol"]
        if meta.get("moments") is not None:
            ro.moments = Moments.from_arrays(arrays)
        ro.lineage = [dict(u) for u in meta.get("lineage") or []]
        ro.metadata = dict(meta)
        return ro

    def save(self, path: str | Path) -> Path:
        """Write the readout's :meth:`state` as a model file (docs/readout.md), atomically.

        The state is checked as loading checks it first, so a file that is written also loads.

        Args:
            path: the file to write (no suffix is added); its folder is created.

        Returns:
            ``path`` as a :class:`~pathlib.Path`.

        Raises:
            NotFittedError: the readout has not been fitted.
            S2LDataError: the state would not load, e.g. a window starting before SHAKE_END
                (``window.delay_s`` < 0); the message names the field.
        """
        state = self.state()
        try:
            check_state(state["arrays"], state["metadata"])
        except S2LDataError as exc:
            raise S2LDataError(f"cannot save this readout: {exc}") from None
        return write_model_file(state, path)

    @classmethod
    def load(cls, path: str | Path, *, channels: Sequence[str] | None = None,
             sample_rate: float | Sequence[float] | None = None) -> Readout:
        """Read a model file and, given ``channels`` / ``sample_rate``, check it fits the stream.

        Args:
            path: a file written by :meth:`save`.
            channels: the stream's channel names, checked with :meth:`check_compatible`.
            sample_rate: the stream's rate (one per stream for a fused readout).

        Returns:
            The fitted readout; ``metadata`` holds the file's whole JSON metadata.

        Raises:
            ModelFileError: missing, corrupt, edited or inconsistent file.
            ModelVersionError: written in a newer format version.
            ModelCompatibilityError: the readout does not fit ``channels`` / ``sample_rate``.
        """
        arrays, meta = read_model_file(path)
        try:
            ro = cls.from_state({"arrays": arrays, "metadata": meta})
        except S2LDataError as exc:   # checksums passed: an inconsistent writer (or an edited format 1 file)
            raise ModelFileError(f"{path}: inconsistent model file ({exc}); re-save it from the "
                                 "training run") from None
        if channels is not None or sample_rate is not None:
            ro.check_compatible(channels=channels, sample_rate=sample_rate)
        return ro

    def __repr__(self) -> str:
        state = (f"fitted: {self.n_features} features -> {self.n_outputs} outputs, "
                 f"{len(self.train_trial_ids)} trials") if self.is_fitted else "not fitted"
        return f"Readout(representation={self.representation!r}, ridge={self.ridge}, {state})"


__all__ = [
    "Readout", "LinearParams", "RawStats", "fit_design", "fit_raw_stats", "raw_stats",
    "gram_solve", "training_data_hash", "CONSTANT_RTOL", "GRAM_RTOL",
]

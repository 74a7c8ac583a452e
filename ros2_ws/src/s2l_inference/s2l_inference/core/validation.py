"""Validation protocols of the paper and their results.

* :func:`balanced_loo` - the paper's "leave-one-trial-per-group" LOO: fold j holds out the j-th
  trial (in trial order) of every class and trains on the rest; every trial is tested once.
* :func:`leave_one_out` - plain LOO (one trial per fold; Task II C/D).
* :func:`kfold` - k contiguous folds, optionally shuffled with a seed.
* :func:`train_test_by_label` - train on some labels, test on others (interpolation and
  extrapolation: Task II E, Task III, Figure 6A). A test trial whose label is also a training
  label is held out of its own model (one extra fold per such trial), so no trial is ever
  predicted by a readout that saw it; the others share one model trained on all training-label
  trials.

``engine="fast"`` (default) extracts features / raw sufficient statistics once and refits per fold
with the same kernels as :class:`Readout`; ``engine="naive"`` is the literal reference (recompute
features from the trials of every fold, stack all frames, ``np.linalg.pinv``) used by the tests
and ``bench/bench_readout.py`` to show the fast path is exact.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import InsufficientDataError, LabelError, S2LConfigError, S2LDataError
from .features import Prepared, prepare, raw_frames, segment_lengths, summary_features
from .moments import Moments
from .readout import (
    REPRESENTATIONS,
    LinearParams,
    check_ridge,
    fit_design,
    normalisation,
    pinv_rcond,
    raw_moments,
    raw_stats,
)
from .targets import TargetScheme, as_scheme


@dataclass(frozen=True, eq=False)
class Fold:
    """One fold: trial indices to train on and to test."""

    train: np.ndarray
    test: np.ndarray


def _groups(labels: Sequence[str]) -> dict[str, list[int]]:
    g: dict[str, list[int]] = {}
    for i, l in enumerate(labels):
        g.setdefault(l, []).append(i)
    return g


def _complement(n: int, test: Sequence[int]) -> np.ndarray:
    mask = np.ones(n, dtype=bool)
    mask[list(test)] = False
    return np.flatnonzero(mask)


def balanced_folds(labels: Sequence[str]) -> list[Fold]:
    """Fold j tests the j-th trial of every class (classes with fewer trials sit out late folds)."""
    groups = _groups(labels)
    small = {l: len(g) for l, g in groups.items() if len(g) < 2}
    if small:
        raise InsufficientDataError(
            f"balanced leave-one-trial-per-group needs >= 2 trials per class, but {small} "
            "(label: trials); record more trials of these classes or use leave_one_out")
    n = len(labels)
    folds = []
    for j in range(max(len(g) for g in groups.values())):
        test = sorted(g[j] for g in groups.values() if j < len(g))
        folds.append(Fold(_complement(n, test), np.array(test)))
    return folds


def loo_folds(n: int) -> list[Fold]:
    """Leave-one-out: fold i tests trial i."""
    return [Fold(_complement(n, [i]), np.array([i])) for i in range(n)]


def kfold_folds(n: int, k: int, seed: int | None = None) -> list[Fold]:
    """``k`` contiguous folds of ``n`` trials (2 <= k <= n), permuted first when ``seed`` is given."""
    if not (isinstance(k, (int, np.integer)) and 2 <= k <= n):
        raise S2LConfigError(f"k-fold needs 2 <= k <= number of trials ({n}), got k={k!r}")
    order = np.arange(n) if seed is None else np.random.default_rng(seed).permutation(n)
    return [Fold(_complement(n, part), np.sort(part)) for part in np.array_split(order, int(k))]


def label_folds(labels: Sequence[str], train_labels: Sequence[str], test_labels: Sequence[str]) -> list[Fold]:
    """Folds that train on the trials of ``train_labels`` and test those of ``test_labels``.

    The test trials whose label is not trained on form one fold; a test trial whose label is also
    trained on is left out of training in a fold of its own.
    """
    train_set, test_set = set(train_labels), set(test_labels)
    present = set(labels)
    for nm, s in (("training", train_set), ("test", test_set)):
        absent = sorted(s - present)
        if absent:
            raise InsufficientDataError(f"no trials with {nm} label(s) {absent}; check the labels or collect those "
                                        "trials")
    train = np.array([i for i, l in enumerate(labels) if l in train_set])
    shared = [i for i, l in enumerate(labels) if l in test_set and l in train_set]
    unseen = [i for i, l in enumerate(labels) if l in test_set and l not in train_set]
    folds = [Fold(train, np.array(unseen))] if unseen else []
    folds += [Fold(train[train != i], np.array([i])) for i in shared]
    return folds


# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Confusion:
    """Counts ``matrix[i, j]`` of trials with true label ``true_labels[i]`` decoded as ``pred_labels[j]``."""

    true_labels: tuple[str, ...]
    pred_labels: tuple[str, ...]
    matrix: np.ndarray

    def format(self) -> str:
        """The matrix as a text table (rows: true labels, columns: decoded labels)."""
        w = max(6, *(len(l) + 1 for l in self.true_labels + self.pred_labels))
        head = "true\\pred".ljust(w + 3) + "".join(l.rjust(w) for l in self.pred_labels)
        rows = [t.ljust(w + 3) + "".join(str(int(v)).rjust(w) for v in r)
                for t, r in zip(self.true_labels, self.matrix)]
        return "\n".join([head] + rows)


@dataclass(frozen=True)
class RegressionStat:
    """Mean and std of one output component over the trials of one true label."""

    label: str
    true_value: float
    mean: float
    std: float
    n: int


@dataclass(frozen=True, eq=False)
class CellAccuracy:
    """Outputs rounded to the nearest cell, matched against the true offsets."""

    correct: int
    total: int
    cells: np.ndarray
    predicted_cells: np.ndarray

    @property
    def accuracy(self) -> float:
        """The fraction correct (NaN without trials)."""
        return self.correct / self.total if self.total else float("nan")

    @property
    def counts(self) -> str:
        """The count as text, e.g. ``"7/12"``."""
        return f"{self.correct}/{self.total}"

    @property
    def chance(self) -> float:
        """The chance level, 1 / number of cells."""
        return 1.0 / len(self.cells)


@dataclass(frozen=True, eq=False)
class ValidationResult:
    """Per-trial results of a protocol, in trial order of the tested trials.

    ``indices[i]`` is the position of tested trial i in the input list (all trials for LOO
    protocols). ``outputs`` are the readout outputs ybar; ``predicted`` the decoded labels.
    """

    protocol: str
    representation: str
    scheme: TargetScheme
    candidates: tuple[str, ...]
    indices: np.ndarray
    trial_ids: tuple[str, ...]
    labels: tuple[str, ...]
    outputs: np.ndarray
    predicted: tuple[str, ...]
    margins: np.ndarray
    distances: np.ndarray
    fold_of: np.ndarray
    n_folds: int
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def is_correct(self) -> np.ndarray:
        """(N,) bool: the decoded label is the true one."""
        return np.array([p == t for p, t in zip(self.predicted, self.labels)], dtype=bool)

    @property
    def correct(self) -> int:
        """The number of trials decoded right."""
        return int(self.is_correct.sum())

    @property
    def total(self) -> int:
        """The number of tested trials."""
        return len(self.labels)

    @property
    def accuracy(self) -> float:
        """The fraction decoded right (NaN without trials)."""
        return self.correct / self.total if self.total else float("nan")

    @property
    def counts(self) -> str:
        """The paper's form, e.g. ``"78/80"``."""
        return f"{self.correct}/{self.total}"

    @property
    def confusion(self) -> Confusion:
        """The confusion matrix: true labels (in scheme order) by candidates."""
        true = tuple(l for l in self.scheme.labels if l in set(self.labels))
        pred = self.candidates
        m = np.zeros((len(true), len(pred)), dtype=np.int64)
        ti = {l: i for i, l in enumerate(true)}
        pi = {l: i for i, l in enumerate(pred)}
        for t, p in zip(self.labels, self.predicted):
            m[ti[t], pi[p]] += 1
        return Confusion(true, pred, m)

    def regression(self, component: int = 0, ddof: int = 0) -> dict[str, RegressionStat]:
        """Mean +- std (``ddof``, default population) of output ``component`` per true label."""
        out: dict[str, RegressionStat] = {}
        y = self.outputs[:, component]
        lab = np.array(self.labels)
        for l in self.scheme.labels:
            sel = lab == l
            if sel.any():
                v = y[sel]
                sd = float(v.std(ddof=ddof)) if v.size > ddof else float("nan")
                out[l] = RegressionStat(l, float(self.scheme.vector(l)[component]), float(v.mean()), sd, int(v.size))
        return out

    def exact_cell_accuracy(self, cells: Sequence[float] | None = None, component: int = 0) -> CellAccuracy:
        """Round output ``component`` to the nearest cell and count matches with the true offset.

        ``cells`` defaults to the integer grid -4..+4; ties go to the lower cell.
        """
        if cells is None:
            c = np.arange(-4, 5, dtype=np.float64)
        else:
            c = np.sort(np.asarray(cells, dtype=np.float64).ravel())
        if c.size == 0:
            raise S2LConfigError("exact-cell accuracy needs at least one cell")
        truth = np.array([self.scheme.vector(l)[component] for l in self.labels])
        missing = sorted(set(truth.tolist()) - set(c.tolist()))
        if missing:
            raise S2LConfigError(f"true values {missing} are not cells of {c.tolist()}; include them in cells")
        y = self.outputs[:, component]
        pred = c[np.argmin(np.abs(y[:, None] - c[None, :]), axis=1)]
        return CellAccuracy(int((pred == truth).sum()), int(truth.size), c, pred)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (per-trial rows included)."""
        conf = self.confusion
        return {
            "protocol": self.protocol, "representation": self.representation,
            "scheme": self.scheme.name, "candidates": list(self.candidates),
            "correct": self.correct, "total": self.total, "counts": self.counts,
            "accuracy": self.accuracy, "n_folds": self.n_folds, "params": dict(self.params),
            "confusion": {"true": list(conf.true_labels), "pred": list(conf.pred_labels),
                          "matrix": conf.matrix.tolist()},
            "trials": [
                {"index": int(i), "trial_id": tid, "label": l, "predicted": p, "fold": int(f),
                 "output": o.tolist(), "margin": float(m) if np.isfinite(m) else None}
                for i, tid, l, p, f, o, m in zip(self.indices, self.trial_ids, self.labels, self.predicted,
                                                 self.fold_of, self.outputs, self.margins)
            ],
        }

    def __repr__(self) -> str:
        return (f"ValidationResult({self.protocol}, {self.representation}: {self.counts} correct, "
                f"{self.n_folds} folds)")


# ----------------------------------------------------------------------------------------------


def _zscore_literal(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    mean = X.mean(axis=0)
    scale, active = normalisation(mean, X.std(axis=0), np.abs(X).max(axis=0))
    return mean, scale, active


def naive_fold_outputs(train: Sequence[Prepared], Y: np.ndarray, test: Sequence[Prepared],
                       representation: str, ridge: float = 0.0, early: float = 0.35,
                       late: float = 0.35) -> np.ndarray:
    """Reference refit of one fold, written as literally as the paper (slow; for checking)."""
    if representation == "summary":
        Xtr = np.array([summary_features([p], early, late)[0] for p in train])
        Ytr = Y
    else:
        frames = [raw_frames(p) for p in train]
        Xtr = np.vstack(frames)
        Ytr = np.repeat(Y, [f.shape[0] for f in frames], axis=0)
    mean, scale, active = _zscore_literal(Xtr)
    Z = np.where(active, (Xtr - mean) / scale, 0.0)
    A = np.hstack([np.ones((Z.shape[0], 1)), Z])
    if ridge == 0.0:
        C = np.linalg.pinv(A, rcond=pinv_rcond(A.shape)) @ Ytr
    else:
        n = Z.shape[0]
        ybar = Ytr.mean(axis=0)
        Za = Z[:, active]
        W = np.linalg.solve(Za.T @ Za / n + ridge * np.eye(Za.shape[1]), Za.T @ (Ytr - ybar) / n)
        C = np.zeros((A.shape[1], Y.shape[1]))
        C[1 + np.flatnonzero(active)] = W
        C[0] = ybar - Za.mean(axis=0) @ W
    out = []
    for p in test:
        x = summary_features([p], early, late) if representation == "summary" else raw_frames(p)
        z = np.where(active, (x - mean) / scale, 0.0)
        frame_out = np.hstack([np.ones((z.shape[0], 1)), z]) @ C   # eq. eq-linear-readout
        out.append(frame_out.mean(axis=0))                          # ybar: frame average
    return np.array(out)


def cross_validate(trials: Sequence[Any], labels: Sequence[Any] | None, targets_by_label: Any,
                   folds: Sequence[Fold], *, representation: str = "summary",
                   candidates: Sequence[Any] | None = None, ridge: float = 0.0,
                   early: float = 0.35, late: float = 0.35, engine: str = "fast",
                   protocol: str = "custom", _prepared: tuple[list[Prepared], list[str]] | None = None,
                   ) -> ValidationResult:
    """Run explicit folds. Each fold trains a readout on ``fold.train`` and predicts ``fold.test``."""
    if representation not in REPRESENTATIONS:
        raise S2LConfigError(f"representation must be one of {REPRESENTATIONS}, got {representation!r}")
    if engine not in ("fast", "naive"):
        raise S2LConfigError(f"engine must be 'fast' or 'naive', got {engine!r}")
    ridge = check_ridge(ridge)
    scheme = as_scheme(targets_by_label)
    prep, canon = _prepared if _prepared is not None else _prepare_labelled(trials, labels, scheme)
    segment_lengths(max(prep[0].n_frames), early, late)
    n = len(prep)
    cand = scheme.subset(candidates)
    Y = scheme.targets_for(canon)
    seen = np.zeros(n, dtype=bool)
    for j, f in enumerate(folds):
        if len(f.train) < 2:
            raise InsufficientDataError(
                f"fold {j} would train on {len(f.train)} trial(s); a readout needs >= 2 - collect "
                "more trials or use a protocol that holds out fewer")
        if len(f.test) == 0 or seen[f.test].any() or np.isin(f.test, f.train).any():
            raise S2LConfigError(f"fold {j}: test sets must be non-empty, disjoint, and not in the training set")
        seen[f.test] = True
    if not folds:
        raise S2LConfigError("no folds to run")
    k = Y.shape[1]
    outputs = np.full((n, k), np.nan)
    fold_of = np.full(n, -1, dtype=np.int64)
    if engine == "naive":
        for j, f in enumerate(folds):
            outputs[f.test] = naive_fold_outputs([prep[i] for i in f.train], Y[f.train],
                                                 [prep[i] for i in f.test], representation, ridge, early, late)
            fold_of[f.test] = j
    elif representation == "summary":
        F = summary_features(prep, early, late)
        if ridge > 0 or min(len(f.train) for f in folds) >= GRAM_ROWS_PER_FEATURE * (F.shape[1] + 1):
            # the Gram solves the fold exactly (to rounding): take the held-out rows out of the total
            folds_out = _downdated(Moments.of_rows(F, Y), np.abs(F), folds,
                                   lambda t: Moments.of_rows(F[t], Y[t]), ridge)
            for j, (f, params) in enumerate(zip(folds, folds_out)):
                outputs[f.test] = params.predict(F[f.test])
                fold_of[f.test] = j
        else:   # ridge 0 with few rows per feature: the paper's pseudoinverse of the design, per fold
            for j, f in enumerate(folds):
                outputs[f.test] = fit_design(F[f.train], Y[f.train], ridge).predict(F[f.test])
                fold_of[f.test] = j
    else:
        st = raw_stats([raw_frames(p) for p in prep])
        folds_out = _downdated(raw_moments(st, Y), st.maxabs, folds,
                               lambda t: raw_moments(st.take(t), Y[t]), ridge)
        for j, (f, params) in enumerate(zip(folds, folds_out)):
            outputs[f.test] = params.predict(st.mean[f.test])
            fold_of[f.test] = j
    tested = np.flatnonzero(seen)
    dec = cand.decode(outputs[tested])
    return ValidationResult(
        protocol=protocol, representation=representation, scheme=scheme, candidates=cand.labels,
        indices=tested, trial_ids=tuple(prep[i].trial_id or f"#{i}" for i in tested),
        labels=tuple(canon[i] for i in tested), outputs=outputs[tested], predicted=dec.labels,
        margins=dec.margin, distances=dec.distances, fold_of=fold_of[tested], n_folds=len(folds),
        params={"ridge": ridge, "early": early, "late": late, "engine": engine},
    )


#: the summary's ridge-0 folds are solved through the Gram (downdated) from this many training
#: rows per feature on; below it the Gram's squared condition number costs digits against the
#: paper's pseudoinverse of the design (core/moments.py), which is then refitted per fold
GRAM_ROWS_PER_FEATURE = 2


def _downdated(total: Moments, maxabs: np.ndarray, folds: Sequence[Fold], part_of, ridge: float):
    """Each fold's readout from the total moments without the rows the fold does not train on.

    A fold of a leave-some-out protocol leaves out k trials: O(k D^2 + D^3), so the protocol
    grows linearly with the number of trials. A fold that trains on fewer trials than it
    leaves out (train_test_by_label) takes the moments of its training trials directly.

    Args:
        total: the moments of every trial.
        maxabs: (N, D) each trial's largest |x| (a maximum cannot be downdated: the largest of
            the trials that stay is looked up among each feature's top values).
        folds: the folds.
        part_of: trial indices -> the moments of those trials.
        ridge: the ridge strength.

    Returns:
        One LinearParams per fold.
    """
    n = maxabs.shape[0]
    outs = [_complement(n, f.train) for f in folds]
    m = min(max(len(o) for o in outs) + 1, n)
    order = np.argsort(-maxabs, axis=0, kind="stable")[:m]          # (m, D) each feature's top trials
    cols = np.arange(maxabs.shape[1])
    params = []
    for f, out in zip(folds, outs):
        if len(out) > len(f.train):
            params.append(LinearParams(*part_of(f.train).solve(ridge)))
            continue
        first = np.argmax(~np.isin(order, out), axis=0)               # the largest trial that stays
        kept = maxabs[order[first, cols], cols]
        params.append(LinearParams(*total.remove(part_of(out), kept).solve(ridge)))
    return params


def _prepare_labelled(trials: Sequence[Any], labels: Sequence[Any] | None,
                      scheme: TargetScheme) -> tuple[list[Prepared], list[str]]:
    prep = prepare(trials, what="trials")
    if labels is None:
        labels = [p.label for p in prep]
        if any(l is None for l in labels):
            raise LabelError("labels=None needs every trial to carry a label (Trial.label); pass labels")
    labels = list(labels)
    if len(labels) != len(prep):
        raise S2LDataError(f"{len(labels)} labels for {len(prep)} trials; give one label per trial")
    return prep, scheme.resolve_all(labels)


def balanced_loo(trials: Sequence[Any], labels: Sequence[Any] | None, targets_by_label: Any,
                 representation: str = "summary", candidates: Sequence[Any] | None = None,
                 **kw: Any) -> ValidationResult:
    """The paper's balanced leave-one-trial-per-group validation (Task I)."""
    scheme = as_scheme(targets_by_label)
    prep, canon = _prepare_labelled(trials, labels, scheme)
    return cross_validate(prep, None, scheme, balanced_folds(canon), representation=representation,
                          candidates=candidates, protocol="balanced_loo", _prepared=(prep, canon), **kw)


def leave_one_out(trials: Sequence[Any], labels: Sequence[Any] | None, targets_by_label: Any,
                  representation: str = "summary", candidates: Sequence[Any] | None = None,
                  **kw: Any) -> ValidationResult:
    """Plain leave-one-out (Task II C/D)."""
    scheme = as_scheme(targets_by_label)
    prep, canon = _prepare_labelled(trials, labels, scheme)
    if len(prep) < 3:
        raise InsufficientDataError(f"leave-one-out needs >= 3 trials (2 to train), got {len(prep)}")
    return cross_validate(prep, None, scheme, loo_folds(len(prep)), representation=representation,
                          candidates=candidates, protocol="leave_one_out", _prepared=(prep, canon), **kw)


def kfold(trials: Sequence[Any], labels: Sequence[Any] | None, targets_by_label: Any,
          representation: str = "summary", candidates: Sequence[Any] | None = None, k: int = 5,
          seed: int | None = None, **kw: Any) -> ValidationResult:
    """k-fold cross-validation (contiguous folds; shuffled first when ``seed`` is given)."""
    scheme = as_scheme(targets_by_label)
    prep, canon = _prepare_labelled(trials, labels, scheme)
    return cross_validate(prep, None, scheme, kfold_folds(len(prep), k, seed), representation=representation,
                          candidates=candidates, protocol=f"kfold(k={k})", _prepared=(prep, canon), **kw)


def train_test_by_label(trials: Sequence[Any], labels: Sequence[Any] | None, targets_by_label: Any,
                        train_labels: Sequence[Any], test_labels: Sequence[Any],
                        representation: str = "summary", candidates: Sequence[Any] | None = None,
                        **kw: Any) -> ValidationResult:
    """Train on trials with ``train_labels``, test on trials with ``test_labels``.

    For example Figure 6A: train -3,-1,+1,+3, test -2,+2.
    """
    scheme = as_scheme(targets_by_label)
    prep, canon = _prepare_labelled(trials, labels, scheme)
    tr, te = scheme.resolve_all(train_labels), scheme.resolve_all(test_labels)
    if not tr or not te:
        raise S2LConfigError("train_labels and test_labels must both be non-empty")
    return cross_validate(prep, None, scheme, label_folds(canon, tr, te), representation=representation,
                          candidates=candidates, protocol=f"train{tr}->test{te}", _prepared=(prep, canon), **kw)


__all__ = [
    "Fold", "balanced_folds", "loo_folds", "kfold_folds", "label_folds", "cross_validate",
    "balanced_loo", "leave_one_out", "kfold", "train_test_by_label", "ValidationResult",
    "Confusion", "RegressionStat", "CellAccuracy", "naive_fold_outputs",
]

"""Validation protocols: fold structure, fast == naive refit (1e-9), results, bad input."""

import numpy as np
import pytest

from s2l_inference.core import (
    InsufficientDataError,
    LabelError,
    Readout,
    S2LConfigError,
    S2LDataError,
    balanced_folds,
    balanced_loo,
    bar_scheme,
    cross_scheme,
    cross_validate,
    dynamic_summary,
    kfold,
    leave_one_out,
    train_test_by_label,
)
from s2l_inference.core.validation import ValidationResult

CROSS = [f"coor{1 + i % 4}" for i in range(16)]


def test_balanced_folds_hold_out_jth_trial_of_every_class():
    labels = ["a", "b", "b", "a", "c", "a", "c", "b", "c"]
    folds = balanced_folds(labels)
    assert [f.test.tolist() for f in folds] == [[0, 1, 4], [2, 3, 6], [5, 7, 8]]
    for f in folds:
        assert sorted(f.train.tolist() + f.test.tolist()) == list(range(9))


def literal_balanced_loo(trials, labels, scheme, representation):
    """Independent oracle: refit per fold from scratch with np.linalg.pinv."""
    groups = {}
    for i, l in enumerate(labels):
        groups.setdefault(l, []).append(i)
    out = np.zeros((len(trials), scheme.dim))
    for j in range(max(map(len, groups.values()))):
        test = [g[j] for g in groups.values() if j < len(g)]
        train = [i for i in range(len(trials)) if i not in test]
        Y = scheme.targets_for([labels[i] for i in train])
        if representation == "summary":
            X = np.array([dynamic_summary(trials[i]) for i in train])
            Yr = Y
        else:
            X = np.vstack([trials[i] for i in train])
            Yr = np.repeat(Y, [len(trials[i]) for i in train], axis=0)
        mu, sd = X.mean(0), X.std(0)
        C = np.linalg.pinv(np.column_stack([np.ones(len(X)), (X - mu) / sd])) @ Yr
        for i in test:
            x = dynamic_summary(trials[i])[None] if representation == "summary" else trials[i]
            out[i] = (np.column_stack([np.ones(len(x)), (x - mu) / sd]) @ C).mean(0)
    return out


@pytest.mark.parametrize("representation", ["summary", "raw"])
def test_balanced_loo_matches_independent_oracle(synth, representation):
    tr = synth(CROSS, T=150, C=3, seed=11, noise=0.4)
    res = balanced_loo(tr, CROSS, cross_scheme(), representation=representation)
    np.testing.assert_allclose(res.outputs, literal_balanced_loo(tr, CROSS, cross_scheme(), representation), atol=1e-9)
    assert res.n_folds == 4 and res.total == 16


@pytest.mark.parametrize("representation", ["summary", "raw"])
@pytest.mark.parametrize("ridge", [0.0, 0.05])
@pytest.mark.parametrize("protocol", ["balanced", "loo", "kfold", "labels"])
def test_fast_engine_equals_naive_refit(synth, representation, ridge, protocol):
    tr = synth(CROSS, T=100, C=3, seed=12, noise=0.3)
    kw = dict(representation=representation, ridge=ridge)
    run = {
        "balanced": lambda e: balanced_loo(tr, CROSS, "cross", engine=e, **kw),
        "loo": lambda e: leave_one_out(tr, CROSS, "cross", engine=e, **kw),
        "kfold": lambda e: kfold(tr, CROSS, "cross", k=3, seed=1, engine=e, **kw),
        "labels": lambda e: train_test_by_label(tr, CROSS, "cross", ["coor1", "coor2", "coor3"],
                                                ["coor3", "coor4"], engine=e, **kw),
    }[protocol]
    fast, naive = run("fast"), run("naive")
    np.testing.assert_allclose(fast.outputs, naive.outputs, atol=1e-9, rtol=0)
    assert fast.predicted == naive.predicted and np.array_equal(fast.indices, naive.indices)


def test_result_fields(synth):
    tr = synth(CROSS, T=150, C=3, seed=13, noise=0.8)
    res = balanced_loo(tr, CROSS, cross_scheme())
    assert res.labels == tuple(CROSS) and len(res.predicted) == 16
    assert res.correct == sum(p == t for p, t in zip(res.predicted, CROSS))
    assert res.counts == f"{res.correct}/16"
    conf = res.confusion
    assert conf.true_labels == conf.pred_labels == ("coor1", "coor2", "coor3", "coor4")
    assert conf.matrix.sum() == 16 and np.trace(conf.matrix) == res.correct
    assert (conf.matrix.sum(axis=1) == 4).all()
    expected = cross_scheme().decode(res.outputs)
    assert res.predicted == expected.labels
    np.testing.assert_allclose(res.margins, expected.margin)
    d = res.to_dict()
    assert d["counts"] == res.counts and len(d["trials"]) == 16 and d["trials"][0]["label"] == "coor1"
    assert "coor1" in conf.format()


def test_candidate_set_restricts_decoding(synth):
    labels = ["-2", "+2"] * 6
    tr = synth(labels, "bar", T=120, C=3, seed=14)
    res = leave_one_out(tr, labels, bar_scheme(), candidates=["-3", "-2", "+2", "+3"])
    assert res.candidates == ("-3", "-2", "+2", "+3")
    assert set(res.predicted) <= {"-3", "-2", "+2", "+3"}
    assert res.confusion.matrix.shape == (2, 4)
    full = leave_one_out(tr, labels, bar_scheme())
    np.testing.assert_allclose(full.outputs, res.outputs)   # candidates change decoding only


def test_balanced_loo_invariant_to_class_interleaving(synth):
    tr = synth(CROSS, T=100, C=3, seed=15, noise=0.5)
    order = sorted(range(16), key=lambda i: (CROSS[i], i))   # grouped by class, within-class order kept
    a = balanced_loo(tr, CROSS, "cross")
    b = balanced_loo([tr[i] for i in order], [CROSS[i] for i in order], "cross")
    np.testing.assert_allclose(b.outputs, a.outputs[order], atol=1e-10)


def test_figure_6a_interpolation_regression(synth):
    offsets = [-3, -2, -1, 1, 2, 3] * 5
    tr = synth(offsets, "bar", T=150, C=4, seed=16, noise=0.02, coupling=0.3)
    res = train_test_by_label(tr, offsets, bar_scheme(), train_labels=[-3, -1, 1, 3], test_labels=[-2, 2])
    assert set(res.labels) == {"-2", "+2"} and res.total == 10 and res.n_folds == 1
    stats = res.regression()
    assert set(stats) == {"-2", "+2"} and stats["-2"].n == 5 and stats["+2"].true_value == 2.0
    y = res.outputs[:, 0]
    sel = np.array(res.labels) == "+2"
    assert stats["+2"].mean == pytest.approx(y[sel].mean()) and stats["+2"].std == pytest.approx(y[sel].std())
    assert stats["+2"].mean > 0 > stats["-2"].mean
    cells = res.exact_cell_accuracy(cells=range(-3, 4))
    assert cells.total == 10 and cells.chance == pytest.approx(1 / 7)
    assert cells.correct == int((np.clip(np.round(y), -3, 3) == np.where(sel, 2, -2)).sum())


def test_exact_cell_rounding_hand_case():
    scheme = bar_scheme()
    res = ValidationResult(
        protocol="x", representation="summary", scheme=scheme, candidates=scheme.labels,
        indices=np.arange(5), trial_ids=tuple("abcde"), labels=("-2", "-2", "+2", "+2", "+4"),
        outputs=np.array([[-2.4, 0], [-2.6, 0], [1.5, 0], [2.2, 0], [9.0, 0]]),
        predicted=("-2",) * 5, margins=np.zeros(5), distances=np.zeros((5, 9)),
        fold_of=np.zeros(5, int), n_folds=1)
    acc = res.exact_cell_accuracy()           # -2 ok, -3 no, 1.5 -> 1 (tie: lower cell) no, 2 ok, 9 -> 4 ok
    assert acc.counts == "3/5" and acc.predicted_cells.tolist() == [-2, -3, 1, 2, 4]
    with pytest.raises(S2LConfigError, match="not cells"):
        res.exact_cell_accuracy(cells=[-2, 2])
    st = res.regression()
    assert st["-2"].mean == pytest.approx(-2.5) and st["-2"].std == pytest.approx(0.1)
    assert st["-2"].std != pytest.approx(res.regression(ddof=1)["-2"].std)


def test_shared_train_test_label_is_held_out_of_its_own_model(synth):
    labels = ["-3", "+3", "-2", "+2"] * 3
    tr = synth(labels, "bar", T=100, C=3, seed=17)
    res = train_test_by_label(tr, labels, "bar", ["-3", "+3"], ["-3", "+3", "-2", "+2"])
    assert res.total == 12 and res.n_folds == 1 + 6
    i = labels.index("+3")
    train = [j for j, l in enumerate(labels) if l in ("-3", "+3") and j != i]
    ro = Readout().fit([tr[j] for j in train], bar_scheme().targets_for([labels[j] for j in train]))
    k = list(res.indices).index(i)
    np.testing.assert_allclose(res.outputs[k], ro.predict([tr[i]])[0], atol=1e-10)


def test_protocol_errors(synth):
    tr = synth(CROSS, T=60, C=2, seed=18)
    pick = [0, 4, 1, 5, 2, 6, 3]                      # coor4 only once
    with pytest.raises(InsufficientDataError, match=r"\{'coor4': 1\}"):
        balanced_loo([tr[i] for i in pick], [CROSS[i] for i in pick], "cross")
    with pytest.raises(LabelError, match="'coor9'"):
        balanced_loo(tr, CROSS[:15] + ["coor9"], "cross")
    with pytest.raises(S2LDataError, match="15 labels for 16 trials"):
        balanced_loo(tr, CROSS[:15], "cross")
    with pytest.raises(InsufficientDataError, match=">= 3 trials"):
        leave_one_out(tr[:2], CROSS[:2], "cross")
    with pytest.raises(S2LConfigError, match="2 <= k"):
        kfold(tr, CROSS, "cross", k=17)
    with pytest.raises(InsufficientDataError, match=r"no trials with test label\(s\) \['coor1'\]"):
        train_test_by_label(tr[1:4], CROSS[1:4], "cross", ["coor2", "coor3"], ["coor1"])
    with pytest.raises(InsufficientDataError, match="train on 1 trial"):
        train_test_by_label(tr[:4], CROSS[:4], "cross", ["coor1"], ["coor2"])
    with pytest.raises(LabelError, match="'coor7'"):
        balanced_loo(tr, CROSS, "cross", candidates=["coor7"])
    with pytest.raises(S2LConfigError, match="engine"):
        balanced_loo(tr, CROSS, "cross", engine="magic")
    bad = [t.copy() for t in tr]
    bad[5][3, 1] = np.inf
    with pytest.raises(S2LDataError, match="trial 5"):
        balanced_loo(bad, CROSS, "cross")


def test_labels_default_to_trial_labels(synth):
    tr = synth(CROSS, T=80, C=3, seed=19, as_trial=True)
    a = balanced_loo(tr, None, "cross")
    b = balanced_loo([t.data for t in tr], CROSS, "cross")
    np.testing.assert_allclose(a.outputs, b.outputs)
    assert a.trial_ids[0] == "t000" and b.trial_ids[0] == "#0"


def test_cross_validate_rejects_overlapping_folds(synth):
    from s2l_inference.core import Fold
    tr = synth(CROSS[:6], T=50, C=2)
    folds = [Fold(np.array([1, 2, 3]), np.array([0])), Fold(np.array([0, 2, 3]), np.array([0]))]
    with pytest.raises(S2LConfigError, match="disjoint"):
        cross_validate(tr, CROSS[:6], "cross", folds)

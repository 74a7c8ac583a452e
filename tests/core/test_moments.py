"""core/moments.py and Readout.update: adding trials without the raw history equals refitting."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from s2l_inference.core import Readout, Trial
from s2l_inference.core.errors import ModelCompatibilityError, S2LConfigError, S2LDataError
from s2l_inference.core.features import normalisation
from s2l_inference.core.moments import Moments

LABELS = ("coor1", "coor2", "coor3", "coor4")
CHANNELS = [f"c{j}" for j in range(4)]


def trials(n: int, seed: int, T: int = 120, shift: float = 0.0) -> list[Trial]:
    """Labelled ringdowns whose level and amplitude depend on the label (plus ``shift``: drift)."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None] / 100.0
    out = []
    for i in range(n):
        k = i % 4
        x = (0.4 * k + shift + (1 + 0.2 * k) * np.exp(-t / 0.5) * np.sin(2 * np.pi * (3 + k) * t)
             + 0.3 * rng.standard_normal((T, len(CHANNELS))))
        out.append(Trial(x, 100.0, CHANNELS, trial_id=f"s{seed}-{i}", label=LABELS[k]))
    return out


def rel(a, b) -> float:
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("representation", ["summary", "raw"])
@pytest.mark.parametrize("ridge", [1e-3, 0.1])
@pytest.mark.parametrize("k", [1, 3, 12])
def test_update_equals_refit_for_ridge(representation, ridge, k):
    old, new = trials(40, 1), trials(k, 2)
    up = Readout(representation, ridge=ridge).fit_labels(old, None, "cross").update_labels(new)
    ref = Readout(representation, ridge=ridge).fit_labels(old + new, None, "cross")
    assert rel(up.coef_, ref.coef_) < 1e-9
    assert np.allclose(up.params.mean, ref.params.mean, rtol=0, atol=1e-12)
    assert np.allclose(up.params.scale, ref.params.scale, rtol=1e-12, atol=0)   # the z-scoring is refreshed
    assert up.train_trial_ids == ref.train_trial_ids and np.array_equal(up.train_targets, ref.train_targets)


@pytest.mark.parametrize("n_old, tol", [(40, 1e-8), (8, 1e-4)])
def test_update_at_ridge_zero(n_old, tol):
    """lambda = 0: the raw readout is solved through the Gram either way (exact to rounding); the
    summary's refit is the pseudoinverse of the design - with more trials than its 32 features
    the update agrees to rounding, with fewer (minimum-norm in both) to ~1e-6, not 1e-9."""
    old, new = trials(n_old, 3), trials(4, 4)
    raw = Readout("raw").fit_labels(old, None, "cross").update_labels(new)
    assert rel(raw.coef_, Readout("raw").fit_labels(old + new, None, "cross").coef_) < 1e-12
    up = Readout("summary").fit_labels(old, None, "cross").update_labels(new)
    ref = Readout("summary").fit_labels(old + new, None, "cross")
    assert rel(up.predict(new + old), ref.predict(new + old)) < tol


def weighted_refit(F: np.ndarray, Y: np.ndarray, w: np.ndarray, ridge: float) -> np.ndarray:
    """The weighted ridge readout written out: weighted z-scoring, weighted normal equations."""
    W = w.sum()
    mu = w @ F / W
    std = np.sqrt(w @ (F - mu) ** 2 / W)
    scale, active = normalisation(mu, std, np.abs(F).max(axis=0))
    Z = (F[:, active] - mu[active]) / scale[active]
    ybar = w @ Y / W
    A = (Z * w[:, None]).T @ Z / W + ridge * np.eye(Z.shape[1])
    return np.linalg.solve(A, (Z * w[:, None]).T @ (Y - ybar) / W)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 6), st.floats(0.3, 1.0), st.floats(1e-3, 1.0), st.integers(0, 10_000))
def test_forgetting_is_the_weighted_refit(k, gamma, ridge, seed):
    """Two updates with forgetting gamma: rows weigh gamma^2, gamma and 1 (property test)."""
    a, b, c = trials(12, seed), trials(k, seed + 1, shift=0.5), trials(k, seed + 2, shift=1.0)
    ro = Readout("summary", ridge=ridge).fit_labels(a, None, "cross")
    up = ro.update_labels(b, forgetting=gamma).update_labels(c, forgetting=gamma)
    F = ro.summary_of(a + b + c)
    Y = ro.scheme.targets_for([t.label for t in a + b + c])
    w = np.r_[np.full(12, gamma ** 2), np.full(k, gamma), np.ones(k)]
    want = weighted_refit(F, Y, w, ridge)
    got = up.coef_[1:][up.params.active]
    assert rel(got, want) < 1e-8
    assert [u["forgetting"] for u in up.lineage] == [gamma, gamma]


def test_moments_merge_and_remove_are_inverse():
    rng = np.random.default_rng(5)
    X, Y = rng.normal(size=(30, 6)), rng.normal(size=(30, 2))
    whole = Moments.of_rows(X, Y)
    a, b = Moments.of_rows(X[:20], Y[:20]), Moments.of_rows(X[20:], Y[20:])
    merged = a.merge(b)
    back = whole.remove(b, np.abs(X[:20]).max(axis=0))
    for m, ref in ((merged, whole), (back, a)):
        assert m.weight == pytest.approx(ref.weight)
        for f in ("mean", "scatter", "maxabs", "ymean", "cross"):
            np.testing.assert_allclose(getattr(m, f), getattr(ref, f), rtol=1e-12, atol=1e-12)
    with pytest.raises(S2LDataError, match="cannot take out all the rows"):
        a.remove(whole, whole.maxabs)
    with pytest.raises(S2LDataError, match="forgetting factor"):
        a.decay(0.0)


def test_lineage_round_trips_and_names_the_parent(tmp_path):
    ro = Readout("summary", ridge=0.01).fit_labels(trials(16, 6), None, "cross")
    parent = Readout.load(ro.save(tmp_path / "parent.npz"))
    up = parent.update_labels(trials(4, 7))
    back = Readout.load(up.save(tmp_path / "child.npz"))
    assert back.metadata["format_version"] == 4 and back.metadata["train"]["hash_recipe"] == "s2l-update-sha256-v1"
    (u,) = back.lineage
    assert u["parent_model_sha256"] == parent.metadata["model_sha256"]
    assert u["parent_n_trials"] == 16 and u["added_trial_ids"] == [f"s7-{i}" for i in range(4)]
    assert u["parent_train_data_sha256"] == parent.train_data_sha256 != back.train_data_sha256
    np.testing.assert_array_equal(back.predict(trials(4, 8)), up.predict(trials(4, 8)))
    # the child updates again: the lineage grows, the file checks still pass
    grand = back.update_labels(trials(2, 9))
    assert len(Readout.load(grand.save(tmp_path / "grand.npz")).lineage) == 2


def test_a_calibrated_update_adds_prequential_scores():
    from s2l_inference.core import balanced_loo

    old, new = trials(16, 10), trials(4, 11)
    ro = Readout("summary", ridge=0.01).fit_labels(old, None, "cross")
    ro.calibrate(old, balanced_loo(old, None, "cross", ridge=0.01))
    up = ro.update_labels(new)
    y = ro.predict(new)
    fresh = np.sqrt(((y - ro.scheme.targets_for([t.label for t in new])) ** 2).sum(axis=1))
    assert up.calibration.n == ro.calibration.n + 4
    assert np.array_equal(up.calibration.scores, np.sort(np.r_[ro.calibration.scores, fresh]))
    assert up.novelty is ro.novelty and "prequential" in up.calibration_protocol


def test_update_refuses_what_it_cannot_add():
    ro = Readout("summary").fit_labels(trials(12, 12), None, "cross")
    with pytest.raises(S2LDataError, match="no new trials"):
        ro.update_labels([])
    other = [Trial(t.data[:, :3], 100.0, CHANNELS[:3], label=t.label) for t in trials(2, 13)]
    with pytest.raises(ModelCompatibilityError, match="does not match the readout"):
        ro.update_labels(other)
    with pytest.raises(ModelCompatibilityError, match="frames per stream"):
        ro.update_labels(trials(2, 14, T=80))
    with pytest.raises(S2LDataError, match="forgetting factor"):
        ro.update_labels(trials(2, 15), forgetting=1.5)
    old = Readout.from_state({**ro.state(), "metadata": {**ro.state()["metadata"], "moments": None},
                              "arrays": {k: v for k, v in ro.state()["arrays"].items()
                                         if not k.startswith("moments_")}})
    with pytest.raises(S2LConfigError, match="no training statistics"):
        old.update_labels(trials(2, 16))


def test_a_feature_constant_without_the_held_out_rows_stays_inactive_in_the_downdate():
    """The held-out rows carry all of a feature's spread: downdating leaves rounding, never a
    tiny std that would make the feature active (the direct refit marks it constant)."""
    from s2l_inference.core.readout import LinearParams, fit_design

    rng = np.random.default_rng(8)
    X, Y = rng.normal(size=(200, 6)), rng.normal(size=(200, 2))
    X[:, 4] = 3.0
    X[17, 4] = 5.0                      # the only row where feature 4 varies
    keep = np.r_[0:17, 18:200]
    down = Moments.of_rows(X, Y).remove(Moments.of_rows(X[17:18], Y[17:18]), np.abs(X[keep]).max(axis=0))
    got = LinearParams(*down.solve(0.1))
    ref = fit_design(X[keep], Y[keep], 0.1)
    assert not got.active[4] and not ref.active[4]
    np.testing.assert_allclose(got.predict(X[17:18]), ref.predict(X[17:18]), rtol=0, atol=1e-9)

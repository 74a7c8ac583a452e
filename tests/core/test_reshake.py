"""core/reshake.py: Fisher's combination of the shakes' conformal p-values and the stopping rule."""
from __future__ import annotations

import math

import numpy as np
import pytest

from s2l_inference.core.confidence import ConformalCalibration
from s2l_inference.core.errors import S2LConfigError, S2LDataError
from s2l_inference.core.reshake import combine_p_values, decide_by_reshaking, fuse, threshold_of

TARGETS = np.array([0.0, 1.0])   # two candidates on a line: "a" at 0, "b" at 1
CANDS = ("a", "b")


def test_one_shake_is_the_single_shot_decision():
    cal = ConformalCalibration(np.random.default_rng(0).uniform(0, 1, 50), 0.9)
    d = np.array([0.3, 0.7])
    p = cal.p_values(d)
    dec = fuse(CANDS, p[None], d[None])
    assert np.array_equal(combine_p_values(p), p)
    assert dec.label == "a" and dec.shakes == 1
    assert dec.confidence == pytest.approx(float(cal.confidence(d)))


def test_fisher_known_value():
    # two shakes at p = 0.1: T = -4 ln 0.1, chi2 with 4 dof: sf = exp(-T/2) (1 + T/2)
    t = -4 * math.log(0.1)
    assert combine_p_values([[0.1, 1.0], [0.1, 1.0]]) == pytest.approx([math.exp(-t / 2) * (1 + t / 2), 1.0])


def test_combined_p_value_of_the_true_target_is_uniform_for_independent_shakes():
    rng = np.random.default_rng(1)
    p = rng.uniform(size=(20000, 3))   # the true target's p-values of 3 independent shakes
    combined = np.array([combine_p_values(row[:, None])[0] for row in p])
    for alpha in (0.05, 0.1, 0.3):
        assert np.mean(combined < alpha) == pytest.approx(alpha, abs=0.01)


def _outputs(rng, truth, n, grasp_sd, shake_sd, shakes):
    """Outputs of n grasps x shakes: a per-grasp error shared by its shakes plus a per-shake one."""
    g = grasp_sd * rng.standard_normal((n, 1))
    return TARGETS[truth][:, None] + g + shake_sd * rng.standard_normal((n, shakes))


def _run(grasp_sd, shake_sd, error_rate=0.1, max_shakes=3, n=3000, seed=2):
    rng = np.random.default_rng(seed)
    cal_truth = rng.integers(0, 2, 400)
    cal_out = _outputs(rng, cal_truth, 400, grasp_sd, shake_sd, 1)[:, 0]
    cal = ConformalCalibration.from_outputs(cal_out[:, None], TARGETS[cal_truth][:, None], 0.9)
    truth = rng.integers(0, 2, n)
    out = _outputs(rng, truth, n, grasp_sd, shake_sd, max_shakes)
    single = wrong_accepted = shakes = correct = 0
    for y, t in zip(out, truth):
        d = np.abs(y[:, None] - TARGETS[None])
        dec = decide_by_reshaking(CANDS, cal.p_values(d), error_rate, max_shakes, d)
        single += int(np.argmin(d[0]) == t)
        correct += dec.label == CANDS[t]
        wrong_accepted += dec.confident(error_rate) and dec.label != CANDS[t]
        shakes += dec.shakes
    return single / n, correct / n, wrong_accepted / n, shakes / n


def test_reshaking_independent_shakes_keeps_the_error_rate_and_gains_accuracy():
    single, fused, wrong, shakes = _run(grasp_sd=0.0, shake_sd=0.45)
    assert wrong <= 0.1 + 0.015            # the stopping rule's guarantee (independent shakes)
    assert fused > single + 0.05           # averaging independent shakes helps
    assert 1.0 < shakes < 3.0


def test_reshaking_the_same_grasp_cannot_average_a_per_grasp_error():
    single, fused, wrong, _ = _run(grasp_sd=0.45, shake_sd=0.03)
    _, _, wrong_single_shot, _ = _run(grasp_sd=0.45, shake_sd=0.03, max_shakes=1)
    assert fused < single + 0.02           # the shakes repeat the grasp's error
    # and their agreement overstates the evidence: more wrong labels are accepted
    assert wrong > wrong_single_shot + 0.02


def test_ties_are_broken_by_distance_and_the_prediction_set():
    p = np.array([[0.01, 0.01, 0.5]])
    d = np.array([[2.0, 1.5, 0.1]])
    dec = fuse(("x", "y", "z"), p, d)
    assert dec.label == "z" and dec.confidence == pytest.approx(0.99)
    assert fuse(("x", "y", "z"), [[0.01, 0.01, 0.01]], [[2.0, 1.5, 3.0]]).label == "y"
    assert dec.prediction_set(0.9) == ("z",) and dec.prediction_set(0.995) == ("x", "y", "z")
    assert fuse(("only",), [[0.2]]).confidence == 1.0


def test_errors_name_the_fix():
    with pytest.raises(S2LDataError, match="one p-value per candidate"):
        fuse(CANDS, [[0.5, 0.5, 0.5]])
    with pytest.raises(S2LDataError, match=r"\(0, 1\]"):
        combine_p_values([[0.0, 0.5]])
    with pytest.raises(S2LDataError, match="no p-values"):
        combine_p_values(np.zeros((0, 2)))
    with pytest.raises(S2LConfigError, match="error rate"):
        threshold_of(1.0)
    with pytest.raises(S2LConfigError, match="max_shakes"):
        decide_by_reshaking(CANDS, [[0.5, 0.5]], 0.1, 2)
    assert threshold_of(0.1) == pytest.approx(0.9)

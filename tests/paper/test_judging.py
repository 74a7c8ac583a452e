"""The target table of s2l-paper: every row's met / not met judged from hand-made per-seed-set
numbers (no simulation)."""
from __future__ import annotations

import math

import pytest

from s2l_tasks.paper import judging as T

# ------------------------------------------------------------------------ statistics


def test_mean_std_is_the_sample_std_and_nan_for_one_set():
    m, s = T.mean_std([1, 2, 3, 4, 5])
    assert m == 3 and s == pytest.approx(math.sqrt(2.5))
    assert math.isnan(T.mean_std([7])[1])
    assert T.fmt_pm([7]) == "7.0" and T.fmt_pm([]) == "-"
    assert T.fmt_pm([1, 3]) == "2.0 ± 1.4"


def test_falls_is_strict_and_ordered_by_mass():
    assert T.falls({100: 3.0, 40: 2.0, 20: 1.0})
    assert T.falls({20: 1.0, 100: 3.0})
    assert not T.falls({100: 3.0, 40: 3.0, 20: 1.0})
    assert not T.falls({100: 1.0, 40: 2.0, 20: 0.5})


# ------------------------------------------------------------------------ rows


def test_task1_bending_within_6pp_and_lighter_harder():
    ok = T.judge_task1("bending", {100: [78, 77, 79, 78, 78], 40: [68, 70, 66, 68, 67],
                                   20: [54, 50, 58, 55, 53]}, 80, lighter_harder=True)
    assert ok.met and ok.values["diff_pp"]["100"] == pytest.approx(0.0)
    assert ok.per_seed[0] == "78/68/54" and len(ok.per_seed) == 5
    # 20 g mean 58.8/80 = 73.5 % vs 67.5 %: +6.0 pp is still inside; 59.6 is not
    edge = T.judge_task1("bending", {100: [78] * 5, 40: [68] * 5, 20: [58.8] * 5}, 80, True)
    assert edge.met
    out = T.judge_task1("bending", {100: [78] * 5, 40: [68] * 5, 20: [59.6] * 5}, 80, True)
    assert not out.met and "outside" in out.why


def test_task1_lighter_harder_fails_when_the_mean_does_not_fall():
    r = T.judge_task1("bending", {100: [76] * 5, 40: [76] * 5, 20: [56] * 5}, 80, lighter_harder=True)
    assert not r.met and "NO" in r.why
    cam = T.judge_task1("camera", {100: [44] * 3, 40: [45] * 3, 20: [41] * 3}, 48, lighter_harder=False)
    assert cam.met


def test_task1_is_judged_as_a_fraction_of_the_actual_total():
    # quick runs have 12 trials: 11.7/12 = 97.5 % vs 78/80 = 97.5 %
    assert T.judge_task1("bending", {100: [11.7]}, 12, lighter_harder=False).met


def test_am_falls_needs_both_sensings():
    falling = [{100: 3.0, 40: 2.0, 20: 1.0}] * 5
    flat = [{100: 3.0, 40: 3.5, 20: 1.0}] * 5
    assert T.judge_am_falls({"bending": falling, "camera": falling}).met
    r = T.judge_am_falls({"bending": falling, "camera": flat})
    assert not r.met and "camera: mean does NOT fall" in r.why
    # judged on the mean: one non-falling seed set of five does not decide
    mixed = falling[:4] + [{100: 3.0, 40: 3.1, 20: 1.0}]
    r = T.judge_am_falls({"bending": mixed, "camera": falling})
    assert r.met and "falls in 4/5" in r.why


@pytest.mark.parametrize("which, summary, raw, total, met", [
    ("pm2", [10, 10, 11, 9, 10], [6] * 5, 12, True),
    ("pm2", [10, 10, 9, 9, 10], [6] * 5, 12, False),      # mean 9.6 < 10
    ("pm3", [9] * 5, [9] * 5, 12, False),                 # not > raw
    ("pm3", [9] * 5, [8.9] * 5, 12, True),
    ("interp", [20] * 5, [12] * 5, 24, True),
    ("interp", [19] * 5, [12] * 5, 24, False),
    ("pm2", [5] * 5, [1] * 5, 6, True),                  # quick: 5/6 = 10/12
])
def test_task2_rows(which, summary, raw, total, met):
    assert T.judge_task2(which, summary, raw, total).met is met


def test_task3_row_needs_all_three_conditions():
    good = T.judge_task3([10] * 5, [8] * 5, [3.8] * 5, 10)
    assert good.met
    assert not T.judge_task3([10, 10, 10, 10, 9], [9] * 5, [3.9] * 5, 10).met   # one miss on the heavy side
    assert not T.judge_task3([10] * 5, [7] * 5, [3.9] * 5, 10).met
    r = T.judge_task3([10] * 5, [9] * 5, [3.6] * 5, 10)
    assert not r.met and "< 3.7" in r.why


def test_fig6a_row():
    assert T.judge_fig6a([0.55, 0.6, 0.5, 0.6, 0.5], [0.2, 0.3, 0.35, 0.3, 0.3]).met
    assert not T.judge_fig6a([0.5] * 5, [0.2] * 5).met
    r = T.judge_fig6a([0.6] * 5, [0.4] * 5)
    assert not r.met and "> 0.35" in r.why


def test_window_curve_verdict_ties_go_to_the_shorter_window():
    v = T.window_curve_verdict([0.5, 1.0, 2.0, 3.0, 4.0], [0.5, 0.6, 0.7, 0.8, 0.8])
    assert v["best_window_s"] == 3.0 and v["short_drop"] == pytest.approx(0.2)
    assert v["best_in_range"] and v["short_ok"]
    v = T.window_curve_verdict([2.0, 3.0], [0.5, 0.6])
    assert math.isnan(v["short_drop"]) and not v["short_ok"]


def test_fig6b_row_is_judged_on_the_mean_curve():
    W = [0.5, 1.0, 2.0, 3.0, 6.0]
    good = [[0.50, 0.60, 0.65, 0.75, 0.70], [0.55, 0.60, 0.70, 0.72, 0.70]]
    r = T.judge_fig6b(W, good)
    assert r.met and r.values["mean_verdict"]["best_window_s"] == 3.0
    assert r.per_seed == ["3 s/15 pp", "3 s/12 pp"]
    small_drop = [[0.66, 0.70, 0.72, 0.75, 0.70]] * 2       # 5 pp below only
    assert not T.judge_fig6b(W, small_drop).met
    late = [[0.5, 0.5, 0.6, 0.7, 0.8]] * 2                  # best at 6 s
    r = T.judge_fig6b(W, late)
    assert not r.met and "outside" in r.why


def test_tilt_row():
    assert T.judge_tilt([43.3] * 5, [21.8] * 5).met
    assert T.judge_tilt([41.2, 45.1], [21.51, 21.51]).met        # mean 43.15
    assert not T.judge_tilt([43.15] * 5, [23.6] * 5).met
    assert not T.judge_tilt([43.15] * 5, [float("nan")] * 5).met   # a failed regrasp is not met


def test_row_dict_has_the_report_columns():
    d = T.judge_tilt([43.3], [21.8]).to_dict()
    assert {"result", "paper", "target", "simulated", "per_seed", "met", "why", "values"} <= set(d)

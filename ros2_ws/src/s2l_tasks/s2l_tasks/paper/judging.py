"""The rows of ``s2l-paper``'s target table, each judged met / not met over the seed sets.

One pure function per row of the target table (:mod:`.targets`): it takes the per-seed-set
values (plain numbers, so the tests can hand-make them) and returns a :class:`RowResult` with the
per-seed values, mean +- std, the paper's number, the target and whether it is met. Counts are
judged as fractions of their total (the table's "of 12" etc.), so ``--quick`` runs with fewer
trials are judged against the same fractions. Every target is judged on the mean over the seed
sets ("a result on one seed is not a result"); the std over seed sets is the sample std (ddof 1).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

# The paper's numbers and the targets have one definition, the target table that
# s2l-sim calibrate fits the simulator against (on seeds >= TUNING_SEED_MIN).
from .targets import (
    FIG6A_EXACT_NEED,
    FIG6A_SIGMA_MAX,
    FIG6B_BEST_RANGE,
    FIG6B_SHORT_DROP,
    FIG6B_SHORT_S,
    PAPER,
    TASK1_TOL_PP,
    TASK2_NEED,
    TASK3_EXACT_NEED,
    TASK3_HEAVY_Y,
    TASK3_YBAR_NEED,
    TILT_TOL_DEG,
)

EPS = 1e-9                     # float slack of the >= / <= comparisons


# ------------------------------------------------------------------------ statistics


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """(mean, sample std with ddof 1) over seed sets; std is NaN for a single seed set."""
    v = np.asarray(list(values), dtype=np.float64)
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), (float(v.std(ddof=1)) if v.size > 1 else float("nan"))


def fmt_pm(values: Sequence[float], digits: int = 1, unit: str = "") -> str:
    """``mean +- std`` text (just the value when there is only one seed set)."""
    m, s = mean_std(values)
    if not math.isfinite(m):
        return "-"
    if not math.isfinite(s):
        return f"{m:.{digits}f}{unit}"
    return f"{m:.{digits}f} ± {s:.{digits}f}{unit}"


def falls(values_by_mass: Mapping[float, float]) -> bool:
    """True when the value strictly falls with the mass: heaviest largest, lightest smallest."""
    v = [values_by_mass[m] for m in sorted(values_by_mass, reverse=True)]
    return len(v) >= 2 and all(a > b for a, b in zip(v, v[1:]))


# ------------------------------------------------------------------------ rows


@dataclass
class RowResult:
    """One row of the summary table, judged."""

    key: str
    result: str                 # the row's name in the target table
    paper: str
    target: str
    simulated: str              # mean +- std text of the judged quantities
    per_seed: list[str]         # one text per seed set, in seed-set order
    met: bool
    why: str                    # the judged numbers, and which condition failed
    values: dict[str, Any] = field(default_factory=dict)   # the numbers (results.json)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _masses(per_seed: Mapping[float, Sequence[int]]) -> list[float]:
    return sorted(per_seed, reverse=True)


def judge_task1(sensing: str, per_seed: Mapping[float, Sequence[int]], total: int,
                lighter_harder: bool) -> RowResult:
    """Task I raw readout, one sensing: ``per_seed[mass]`` = correct counts (one per seed set)
    out of ``total``. Met when every mass's mean is within +-6 pp of the paper's fraction and,
    with ``lighter_harder``, the mean accuracy strictly falls with the mass."""
    paper = PAPER["task1"][sensing]
    masses = _masses(per_seed)
    missing = [m for m in masses if int(m) not in paper]
    if missing:
        raise KeyError(f"the paper has no Task I {sensing} number for {missing} g")
    diffs = {m: 100.0 * (mean_std(per_seed[m])[0] / total - paper[int(m)][0] / paper[int(m)][1])
             for m in masses}
    within = all(abs(d) <= TASK1_TOL_PP + EPS for d in diffs.values())
    order_ok = falls({m: mean_std(per_seed[m])[0] for m in masses}) if lighter_harder else True
    met = within and order_ok
    fails = [f"{m:g} g {diffs[m]:+.1f} pp" for m in masses if abs(diffs[m]) > TASK1_TOL_PP + EPS]
    why = "diff " + ", ".join(f"{m:g} g {diffs[m]:+.1f} pp" for m in masses)
    if fails:
        why += f"; outside +-{TASK1_TOL_PP:g} pp: {', '.join(fails)}"
    if lighter_harder:
        why += "; lighter harder: " + ("yes" if order_ok else "NO (the mean does not fall with the mass)")
    n = len(next(iter(per_seed.values())))
    return RowResult(
        key=f"task1_{sensing}",
        result=f"Task I raw, {sensing} " + "/".join(f"{m:g}" for m in masses) + f" g (of {total})",
        paper=" / ".join(str(paper[int(m)][0]) for m in masses) + f" (of {paper[int(masses[0])][1]})",
        target=f"each within ±{TASK1_TOL_PP:g} pp" + ("; lighter harder" if lighter_harder else ""),
        simulated=" / ".join(fmt_pm(per_seed[m]) for m in masses),
        per_seed=["/".join(str(int(per_seed[m][i])) for m in masses) for i in range(n)],
        met=met, why=why,
        values={"total": total, "per_seed": {f"{m:g}": list(map(int, per_seed[m])) for m in masses},
                "mean": {f"{m:g}": mean_std(per_seed[m])[0] for m in masses},
                "std": {f"{m:g}": mean_std(per_seed[m])[1] for m in masses},
                "diff_pp": {f"{m:g}": diffs[m] for m in masses}})


def judge_am_falls(per_seed: Mapping[str, Sequence[Mapping[float, float]]]) -> RowResult:
    """A_m against mass: ``per_seed[sensing]`` = one ``{mass: A_m}`` per seed set. Met when the
    mean A_m strictly falls with the mass for every sensing; how many seed sets fall is stated."""
    sensings = list(per_seed)
    means: dict[str, dict[float, float]] = {}
    stds: dict[str, dict[float, float]] = {}
    seed_falls: dict[str, list[bool]] = {}
    for s in sensings:
        masses = sorted(per_seed[s][0], reverse=True)
        means[s] = {m: mean_std([d[m] for d in per_seed[s]])[0] for m in masses}
        stds[s] = {m: mean_std([d[m] for d in per_seed[s]])[1] for m in masses}
        seed_falls[s] = [falls(d) for d in per_seed[s]]
    mean_falls = {s: falls(means[s]) for s in sensings}
    n = len(per_seed[sensings[0]])
    met = all(mean_falls.values())
    why = "; ".join(f"{s}: mean " + ("falls" if mean_falls[s] else "does NOT fall")
                    + f", falls in {sum(seed_falls[s])}/{n} seed sets" for s in sensings)

    def txt(s: str) -> str:
        return f"{s} " + " / ".join(fmt_pm([d[m] for d in per_seed[s]], 2) for m in means[s])

    masses_txt = "/".join(f"{m:g}" for m in means[sensings[0]])
    return RowResult(
        key="task1_am", result=f"A_m against mass ({masses_txt} g)", paper="falls",
        target="falls for both sensings", simulated="; ".join(txt(s) for s in sensings),
        per_seed=[", ".join(f"{s[0]}:{'falls' if seed_falls[s][i] else 'no'}" for s in sensings)
                  for i in range(n)],
        met=met, why=why,
        values={"mean": {s: {f"{m:g}": v for m, v in means[s].items()} for s in sensings},
                "std": {s: {f"{m:g}": v for m, v in stds[s].items()} for s in sensings},
                "per_seed": {s: [{f"{m:g}": float(v) for m, v in d.items()} for d in per_seed[s]]
                             for s in sensings},
                "falls_per_seed": seed_falls, "mean_falls": mean_falls})


_TASK2_NAMES = {"pm2": ("Task II ±2, LOO", "LOO"), "pm3": ("Task II ±3, LOO", "LOO"),
                "interp": ("Task II interpolation (train ±3, test ±2/±3)", "train-test")}


def judge_task2(which: str, summary: Sequence[int], raw: Sequence[int], total: int) -> RowResult:
    """Task II row ``which`` ("pm2", "pm3", "interp"): correct counts per seed set of the summary
    and the raw readout, out of ``total``. Met when the mean summary count reaches the table's
    fraction (10/12, 9/12, 20/24) and is above the mean raw count."""
    need_a, need_b = TASK2_NEED[which]
    ms, mr = mean_std(summary)[0], mean_std(raw)[0]
    enough = ms / total >= need_a / need_b - EPS
    better = ms > mr + EPS
    need = need_a * total / need_b
    why = (f"summary {ms:.1f}/{total} {'>=' if enough else '<'} {need:g}"
           + f"; raw {mr:.1f}/{total}: summary " + ("> raw" if better else "NOT > raw"))
    name = _TASK2_NAMES[which][0]
    return RowResult(
        key=f"task2_{which}", result=f"{name}, {total} trials", paper="summary much better than raw",
        target=f"summary >= {need_a}/{need_b}, and > raw",
        simulated=f"summary {fmt_pm(summary)}, raw {fmt_pm(raw)} (of {total})",
        per_seed=[f"{int(s)} vs {int(r)}" for s, r in zip(summary, raw)],
        met=enough and better, why=why,
        values={"total": total, "summary": list(map(int, summary)), "raw": list(map(int, raw)),
                "summary_mean": ms, "raw_mean": mr, "summary_std": mean_std(summary)[1],
                "raw_std": mean_std(raw)[1]})


def judge_task3(heavy: Sequence[int], exact: Sequence[int], ybar_mean: Sequence[float],
                n_test: int) -> RowResult:
    """Task III (summary readout, train +-3, test +4): per seed set the number of tests decoded on
    the heavy side beyond +2.5 (ybar > 2.5), decoded exactly +4, and the mean ybar. Met when the
    mean heavy count is all of them, the mean exact count >= 8/10 and the mean ybar >= 3.7."""
    mh, me, my = mean_std(heavy)[0], mean_std(exact)[0], mean_std(ybar_mean)[0]
    ok_h = mh >= n_test - EPS
    ok_e = me / n_test >= TASK3_EXACT_NEED[0] / TASK3_EXACT_NEED[1] - EPS
    ok_y = my >= TASK3_YBAR_NEED - EPS
    need_e = TASK3_EXACT_NEED[0] * n_test / TASK3_EXACT_NEED[1]
    why = "; ".join([f"heavy side {mh:.1f}/{n_test}" + ("" if ok_h else f" < {n_test}"),
                     f"exactly +4 {me:.1f}/{n_test}" + ("" if ok_e else f" < {need_e:g}"),
                     f"mean ybar(+4) {my:+.2f}" + ("" if ok_y else f" < {TASK3_YBAR_NEED}")])
    return RowResult(
        key="task3", result=f"Task III: train ±3, test +4 × {n_test}, nine cells",
        paper="consistently accurate",
        target=(f"{n_test}/{n_test} on the heavy side beyond +{TASK3_HEAVY_Y} (the regrasp's 2-cell "
                f"class); >= {TASK3_EXACT_NEED[0]}/{TASK3_EXACT_NEED[1]} decoded +4; "
                f"ȳ(+4) >= {TASK3_YBAR_NEED}"),
        simulated=(f"heavy {fmt_pm(heavy)}, +4 {fmt_pm(exact)} (of {n_test}), "
                   f"ȳ {fmt_pm(ybar_mean, 2)}"),
        per_seed=[f"{int(h)}/{int(e)}/{y:+.2f}" for h, e, y in zip(heavy, exact, ybar_mean)],
        met=ok_h and ok_e and ok_y, why=why,
        values={"n_test": n_test, "heavy": list(map(int, heavy)), "exact": list(map(int, exact)),
                "ybar_mean": [float(y) for y in ybar_mean], "heavy_mean": mh, "exact_mean": me,
                "ybar_mean_mean": my, "ybar_mean_std": mean_std(ybar_mean)[1]})


def judge_fig6a(exact_frac: Sequence[float], sigma: Sequence[float]) -> RowResult:
    """Fig. 6A (summary, train -3/-1/+1/+3, test +-2): per seed set the exact-cell fraction and
    sigma = the larger of the two test positions' output std [cells]. Met when the mean
    exact-cell fraction >= 55 % and the mean sigma <= 0.35 cells."""
    me, ms = mean_std(exact_frac)[0], mean_std(sigma)[0]
    ok_e, ok_s = me >= FIG6A_EXACT_NEED - EPS, ms <= FIG6A_SIGMA_MAX + EPS
    why = (f"exact cell {100 * me:.0f} %" + ("" if ok_e else f" < {100 * FIG6A_EXACT_NEED:.0f} %")
           + f"; sigma {ms:.2f}" + ("" if ok_s else f" > {FIG6A_SIGMA_MAX}") + " cells")
    return RowResult(
        key="fig6a", result="Fig. 6A: train −3, −1, +1, +3, test ±2", paper="55 %, σ 0.16–0.22",
        target=f"exact-cell >= {100 * FIG6A_EXACT_NEED:.0f} %, σ <= {FIG6A_SIGMA_MAX} cells",
        simulated=(f"{fmt_pm([100 * e for e in exact_frac], 0, ' %')}, σ {fmt_pm(sigma, 2)}"),
        per_seed=[f"{100 * e:.0f} %/{s:.2f}" for e, s in zip(exact_frac, sigma)],
        met=ok_e and ok_s, why=why,
        values={"exact_cell": [float(e) for e in exact_frac], "sigma": [float(s) for s in sigma],
                "exact_cell_mean": me, "sigma_mean": ms})


def window_curve_verdict(windows: Sequence[float], acc: Sequence[float]) -> dict[str, Any]:
    """Best window (the shortest of tied maxima) and how far the best of the <= 1 s windows lies
    below it [fraction]; ``drop`` is NaN when no window is <= 1 s."""
    w = [float(x) for x in windows]
    a = np.asarray(acc, dtype=np.float64)
    i = int(np.argmax(a))
    short = [a[j] for j, x in enumerate(w) if x <= FIG6B_SHORT_S + EPS]
    drop = float(a[i] - max(short)) if short else float("nan")
    in_range = FIG6B_BEST_RANGE[0] - EPS <= w[i] <= FIG6B_BEST_RANGE[1] + EPS
    return {"best_window_s": w[i], "best_acc": float(a[i]), "short_drop": drop,
            "best_in_range": bool(in_range),
            "short_ok": bool(math.isfinite(drop) and drop >= FIG6B_SHORT_DROP - EPS)}


def judge_fig6b(windows: Sequence[float], acc_per_seed: Sequence[Sequence[float]]) -> RowResult:
    """Fig. 6B bar, summary: ``acc_per_seed`` = the accuracy at each window, one curve per seed
    set. Judged on the mean curve: met when its best window is in 2.5-3.5 s and the best of the
    <= 1 s windows is at least 10 pp below the best. Per seed set: its best window and drop."""
    A = np.asarray([list(a) for a in acc_per_seed], dtype=np.float64)
    mean_curve = A.mean(axis=0)
    v = window_curve_verdict(windows, mean_curve)
    per = [window_curve_verdict(windows, a) for a in A]
    drop_txt = "no window <= 1 s" if not math.isfinite(v["short_drop"]) else f"{100 * v['short_drop']:.1f} pp"
    why = (f"mean curve: best {v['best_window_s']:g} s ({100 * v['best_acc']:.1f} %)"
           + ("" if v["best_in_range"] else f", outside {FIG6B_BEST_RANGE[0]:g}-{FIG6B_BEST_RANGE[1]:g} s")
           + f"; <= 1 s windows {drop_txt} below"
           + ("" if v["short_ok"] else f" (< {100 * FIG6B_SHORT_DROP:.0f} pp)"))
    return RowResult(
        key="fig6b", result="Fig. 6B bar, summary", paper="3 s best",
        target=(f"best window in {FIG6B_BEST_RANGE[0]:g}–{FIG6B_BEST_RANGE[1]:g} s; <= 1 s windows "
                f">= {100 * FIG6B_SHORT_DROP:.0f} pp below the best"),
        simulated=f"mean curve best {v['best_window_s']:g} s, <= 1 s {drop_txt} below",
        per_seed=[f"{p['best_window_s']:g} s/" + ("-" if not math.isfinite(p["short_drop"])
                                                  else f"{100 * p['short_drop']:.0f} pp") for p in per],
        met=v["best_in_range"] and v["short_ok"], why=why,
        values={"windows": [float(x) for x in windows], "acc_per_seed": A.tolist(),
                "mean_curve": mean_curve.tolist(), "std_curve": (A.std(axis=0, ddof=1).tolist()
                                                                if len(A) > 1 else [float("nan")] * A.shape[1]),
                "mean_verdict": v, "per_seed_verdict": per})


def judge_tilt(first: Sequence[float], second: Sequence[float]) -> RowResult:
    """Task III tilt (static equilibrium, batch) after the first grasp and after the regrasp, one
    value per seed set [deg]. Met when both means are within +-2 deg of 43.15 and 21.51."""
    p1, p2 = PAPER["task3_tilt"]
    m1, m2 = mean_std(first)[0], mean_std(second)[0]
    ok1, ok2 = abs(m1 - p1) <= TILT_TOL_DEG + EPS, abs(m2 - p2) <= TILT_TOL_DEG + EPS
    why = (f"first {m1 - p1:+.2f} deg, regrasp {m2 - p2:+.2f} deg from the paper"
           + ("" if ok1 and ok2 else f" (tolerance ±{TILT_TOL_DEG:g} deg)"))
    return RowResult(
        key="tilt", result="tilt after the first grasp -> after the regrasp",
        paper=f"{p1:.2f}° -> {p2:.2f}°", target=f"±{TILT_TOL_DEG:g}° (batch)",
        simulated=f"{fmt_pm(first, 2, '°')} -> {fmt_pm(second, 2, '°')}",
        per_seed=[f"{a:.2f}->{b:.2f}" for a, b in zip(first, second)],
        met=ok1 and ok2, why=why,
        values={"first": [float(x) for x in first], "second": [float(x) for x in second],
                "first_mean": m1, "second_mean": m2})


__all__ = [
    "RowResult", "mean_std", "fmt_pm", "falls", "judge_task1", "judge_am_falls", "judge_task2", "judge_task3",
    "judge_fig6a", "window_curve_verdict", "judge_fig6b", "judge_tilt",
]

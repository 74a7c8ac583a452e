"""The paper's results as a target table for the simulated rig (issue 10).

One row per result of the paper that the simulated rig must reproduce, with the paper's number,
the target band, a judge (met / not met from the mean over seed sets) and a loss (0 inside the
band, growing with the distance outside it) that the joint calibration (:mod:`.calibrate`)
minimises. Plain Python: a row reads the metrics one seed set produced (:func:`metric_keys`) and
never runs the simulator.

Metric names (one dict per seed set; counts are counts, accuracies fractions)::

    t1_<bending|camera>_<100|40|20>   Task I raw balanced LOO accuracy
    A_<bending|camera>_<100|40|20>    Task I spectral Fisher area A_m (raw, 0-15 Hz)
    t2_<pm2|pm3|interp>_<raw|summary> Task II correct counts (of 12, 12, 24)
    t3_ybar, t3_heavy, t3_exact       Task III: mean ybar(+4), tests with ybar > 2.5, decoded +4 (of 10)
    f6a_exact, f6a_sigma              Fig. 6A exact-cell accuracy, largest per-cell std of ybar
    f6b_windows, f6b_acc              Fig. 6B window lengths [s] and summary LOO accuracy per window
    tilt_first, tilt_second           static tilt [deg]: 60 g at o = +4, then after the regrasp
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

#: The paper's numbers (also the report's, s2l_inference.offline.paper_targets, which imports them)
PAPER = {
    "task1": {  # Fig. 3 C/F/G/H, Sec. 3.1: balanced LOO, correct / total
        "bending": {100: (78, 80), 40: (68, 80), 20: (54, 80)},
        "camera": {100: (44, 48), 40: (44, 48), 20: (41, 48)},
    },
    "task3_tilt": (43.15, 21.51),          # Sec. 3.3 / Fig. 5B [deg]
    "fig6a": {"exact_cell": 0.55, "chance": 1 / 7, "-2": (-2.5, 0.22), "+2": (1.6, 0.16)},
    "fig6b_best_window_s": 3.0,
}
PAPER_TASK1 = PAPER["task1"]
PAPER_TILT = PAPER["task3_tilt"]
TASK1_MASSES = (100, 40, 20)

#: The targets (issue 10's table), one definition for the calibration and the report
TUNING_SEED_MIN = 900_000      #: s2l-sim calibrate tunes on dataset seeds >= this; make paper below
TASK1_TOL_PP = 6.0             #: Task I: each count within +-6 percentage points of the paper
TASK2_NEED = {"pm2": (10, 12), "pm3": (9, 12), "interp": (20, 24)}   # summary >= a of b
TASK2_CANDIDATES = ["-3", "-2", "+2", "+3"]   #: Task II decodes among these (the paper's four offsets)
TASK3_HEAVY_Y = 2.5            #: ybar beyond this = the regrasp's 2-cell class on the heavy side
TASK3_EXACT_NEED = (8, 10)     #: >= 8/10 decoded exactly +4
TASK3_YBAR_NEED = 3.7
FIG6A_EXACT_NEED = 0.55
FIG6A_SIGMA_MAX = 0.35
FIG6B_BEST_RANGE = (2.5, 3.5)
FIG6B_SHORT_S = 1.0            #: windows <= this ...
FIG6B_SHORT_DROP = 0.10        #: ... at least this far (10 pp) below the best
TILT_TOL_DEG = 2.0
TASK1_BAND = TASK1_TOL_PP / 100.0

Metrics = Mapping[str, float]


def mean_metrics(per_seed: Sequence[Metrics]) -> dict[str, object]:
    """Mean over seed sets of every metric (arrays element-wise, e.g. the Fig. 6B curve)."""
    keys = per_seed[0].keys()
    return {k: np.mean([np.asarray(m[k], float) for m in per_seed], axis=0) for k in keys}


def _short(x: float) -> float:
    return max(0.0, float(x))


@dataclass(frozen=True)
class Row:
    """One result of the paper: how to read it from the metrics, the target, met or not."""

    name: str
    paper: str
    target: str
    value: Callable[[Metrics], str]       # the simulated result as text (mean metrics)
    loss: Callable[[Metrics], float]      # 0 when met, > 0 outside the target band
    weight: float = 1.0
    key: str = ""                         # the report's row key (judging.RowResult.key)

    def met(self, m: Metrics) -> bool:
        return self.loss(m) <= 1e-12


def _task1_row(sensing: str) -> Row:
    paper = PAPER_TASK1[sensing]
    total = paper[100][1]

    def loss(m: Metrics) -> float:
        acc = [float(m[f"t1_{sensing}_{g}"]) for g in TASK1_MASSES]
        ref = [paper[g][0] / paper[g][1] for g in TASK1_MASSES]
        out = sum((_short(abs(a - r) - TASK1_BAND) / TASK1_BAND) ** 2 for a, r in zip(acc, ref))
        if sensing == "bending":  # lighter is harder (strictly, as in the paper)
            out += _short(acc[1] - acc[0] + 1e-9) ** 2 * 100 + _short(acc[2] - acc[1] + 1e-9) ** 2 * 100
        return out

    def value(m: Metrics) -> str:
        return " / ".join(f"{float(m[f't1_{sensing}_{g}']) * total:.1f}" for g in TASK1_MASSES)

    return Row(f"Task I raw, {sensing} 100/40/20 g (of {total})",
               " / ".join(str(paper[g][0]) for g in TASK1_MASSES),
               "each within +-6 pp" + ("; lighter harder" if sensing == "bending" else ""), value, loss,
               key=f"task1_{sensing}")


def _am_loss(m: Metrics) -> float:
    out = 0.0
    for s in ("bending", "camera"):
        a = [float(m[f"A_{s}_{g}"]) for g in TASK1_MASSES]
        out += (_short(a[1] / a[0] - 0.98) + _short(a[2] / a[1] - 0.98)) ** 2 * 10
    return out


def _t2_row(key: str, label: str) -> Row:
    need, n = TASK2_NEED[key]

    def loss(m: Metrics) -> float:
        s, r = float(m[f"t2_{key}_summary"]), float(m[f"t2_{key}_raw"])
        return (_short(need - s) / 2.0) ** 2 + (_short(r - s + 0.5) / 2.0) ** 2

    return Row(label, "summary much better than raw" if key != "interp" else "summary better",
               f"summary >= {need}/{n}, and > raw",
               lambda m: f"summary {float(m[f't2_{key}_summary']):.1f} / raw {float(m[f't2_{key}_raw']):.1f}",
               loss, key=f"task2_{key}")


def _t3_loss(m: Metrics) -> float:
    return ((_short(10 - float(m["t3_heavy"])) / 1.0) ** 2
            + (_short(TASK3_EXACT_NEED[0] - float(m["t3_exact"])) / 2.0) ** 2
            + (_short(TASK3_YBAR_NEED - float(m["t3_ybar"])) / 0.2) ** 2)


def _f6a_loss(m: Metrics) -> float:
    return ((_short(FIG6A_EXACT_NEED - float(m["f6a_exact"])) / 0.1) ** 2
            + (_short(float(m["f6a_sigma"]) - FIG6A_SIGMA_MAX) / 0.1) ** 2)


def fig6b_shape(windows: Sequence[float], acc: Sequence[float]) -> tuple[float, float]:
    """(best window [s], how far the best of the <= 1 s windows lies below the best [fraction])."""
    w, a = np.asarray(windows, float), np.asarray(acc, float)
    best = int(np.argmax(a))
    short = a[w <= FIG6B_SHORT_S + 1e-9]
    return float(w[best]), float(a[best] - (short.max() if short.size else a[best]))


def _f6b_loss(m: Metrics) -> float:
    best, drop = fig6b_shape(m["f6b_windows"], m["f6b_acc"])
    off = _short(FIG6B_BEST_RANGE[0] - best) + _short(best - FIG6B_BEST_RANGE[1])
    return (off / 0.5) ** 2 + (_short(FIG6B_SHORT_DROP - drop) / 0.05) ** 2


def _tilt_loss(m: Metrics) -> float:
    return sum((_short(abs(float(m[k]) - ref) - TILT_TOL_DEG) / 1.0) ** 2
               for k, ref in (("tilt_first", PAPER_TILT[0]), ("tilt_second", PAPER_TILT[1])))


ROWS: list[Row] = [
    _task1_row("bending"),
    _task1_row("camera"),
    Row("A_m against mass", "falls", "falls for both sensings",
        lambda m: "; ".join(f"{s} " + " > ".join(f"{float(m[f'A_{s}_{g}']):.2f}" for g in TASK1_MASSES)
                            for s in ("bending", "camera")), _am_loss, key="task1_am"),
    _t2_row("pm2", "Task II +-2, LOO, 12 trials"),
    _t2_row("pm3", "Task II +-3, LOO, 12 trials"),
    _t2_row("interp", "Task II interpolation (train +-3, test +-2/+-3)"),
    Row("Task III: train +-3 (14 + 14), test +4 x 10, nine cells", "consistently accurate",
        "10/10 beyond +2.5; >= 8/10 decoded +4; ybar(+4) >= 3.7",
        lambda m: (f"{float(m['t3_heavy']):.1f}/10 beyond +2.5, {float(m['t3_exact']):.1f}/10 decoded +4, "
                   f"ybar {float(m['t3_ybar']):.2f}"), _t3_loss, key="task3"),
    Row("Fig. 6A: train -3, -1, +1, +3, test +-2", "55 %, sigma 0.16-0.22", "exact-cell >= 55 %, sigma <= 0.35 cells",
        lambda m: f"{float(m['f6a_exact']) * 100:.0f} %, sigma {float(m['f6a_sigma']):.2f}", _f6a_loss,
        key="fig6a"),
    Row("Fig. 6B bar, summary", "3 s best", "best window in 2.5-3.5 s; <= 1 s windows >= 10 pp below the best",
        lambda m: "best {:.1f} s, <= 1 s {:.0f} pp below".format(
            fig6b_shape(m["f6b_windows"], m["f6b_acc"])[0], 100 * fig6b_shape(m["f6b_windows"], m["f6b_acc"])[1]),
        _f6b_loss, key="fig6b"),
    Row("tilt after the first grasp -> after the regrasp", "43.15 -> 21.51 deg", "+-2 deg (batch)",
        lambda m: f"{float(m['tilt_first']):.2f} -> {float(m['tilt_second']):.2f} deg", _tilt_loss, key="tilt"),
]


def total_loss(m: Metrics) -> float:
    """The calibration objective: the weighted sum of every row's loss (0 = every target met)."""
    return float(sum(r.weight * r.loss(m) for r in ROWS))


def table(m: Metrics) -> str:
    """Markdown table: row | paper | target | simulated (mean over seed sets) | met."""
    lines = ["| result | paper | target | simulated (mean) | met |", "|---|---|---|---|---|"]
    for r in ROWS:
        lines.append(f"| {r.name} | {r.paper} | {r.target} | {r.value(m)} | {'yes' if r.met(m) else 'NO'} |")
    return "\n".join(lines)

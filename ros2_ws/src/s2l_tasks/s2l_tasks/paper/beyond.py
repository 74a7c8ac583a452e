"""Beyond the paper (issue 14): how well the readout knows when it is unsure.

Per seed set, on datasets of their own (slots 61.. of :data:`~.seed_sets.DATASET_SLOTS`, never
used to train the report's other readouts nor to tune the simulator):

* **coverage**: a readout is trained and calibrated exactly as ``s2l-train`` does it (the
  protocol's held-out outputs -> conformal scores, :meth:`Readout.calibrate`) on one dataset
  and applied to a second dataset of the same task; the share of test trials whose true label is
  in the prediction set, per coverage level, and the mean set size. Task I per mass (bending and
  camera, raw readout and balanced LOO as in the paper) and the bar (Task II's four offsets,
  summary readout, LOO); Task III's +4 from +-3 as the extrapolation case;
* **anytime decoding**: a ladder of readouts for windows of 0.5 s steps to 3 s, each calibrated
  like the full one (core/anytime.py), on Task II's four offsets and on Task III (+4 and +-3
  test trials); a trial's decision is the first window at which the last three windows agree,
  each with a confidence of at least the threshold (the rule was chosen on probe seeds
  8000-8041, five sets of 40 + 40 bar trials, among: the first confident window, two or three
  agreeing windows, two agreeing singleton prediction sets);
  accuracy and the median decision time per threshold, beside the fixed 3 s readout;
* **re-shake when unsure** (core/reshake.py): a test set of grasps shaken three times each
  (BatchSimulator.iter_reshake: the same grasp, fresh impulses); per trial the stopping rule
  shakes again while the fused confidence is below ``1 - error rate`` (at most three shakes),
  fusing by Fisher's combination of the conformal p-values - either re-shaking the *same grasp*
  or *re-grasping* first (the next shakes are then first shakes of other grasps of the same
  label: independent trials). Accuracy and the mean number of shakes per error rate, beside
  the single shot; and the share of the readout output's variance that belongs to the grasp
  (what a same-grasp re-shake cannot average out). On Task I 20 g bending (the readout of the
  coverage section) and Task III (+4 and +-3 from the +-3 readout);
* **out of distribution**: the share of windows flagged by the Task I 40 g bending readout (the
  first mass in a quick run) and
  by the Task III bar readout, for in-distribution test windows (false alarms) and for windows
  of a wrong container, masses outside the trained one, and no payload.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from s2l_common.labels import BAR_LABELS
from s2l_inference.core import Readout, balanced_loo, leave_one_out
from s2l_inference.core.anytime import Ladder, first_decision
from s2l_inference.core.reshake import DEFAULT_ERROR_RATE, decide_by_reshaking, fuse

from .datasets import Dataset, Generator
from .seed_sets import dataset_seed
from .targets import TASK2_CANDIDATES

#: coverage levels of the coverage-vs-level curve
LEVELS = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
#: the level the summary reports (ComEstimate's default)
LEVEL = 0.9
#: anytime decoding: the ladder's windows [s] and the confidence that ends a trial early
LADDER_WINDOWS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
ANYTIME_THRESHOLD = 0.9
#: the thresholds of the accuracy-vs-decision-time curve
ANYTIME_SWEEP = (0.5, 0.7, 0.8, 0.9, 0.95, 0.99)
#: re-shake: the most shakes per decision, the error rate the summary reports (the sequencer's
#: default) and the error rates of the accuracy-vs-shakes curve
RESHAKE_MAX = 3
#: the shorter policy also reported: at most two shakes (<= 2 on average by construction)
RESHAKE_MAX_SHORT = 2
RESHAKE_ERROR_RATE = DEFAULT_ERROR_RATE
RESHAKE_SWEEP = (0.02, 0.05, 0.1, 0.2, 0.3, 0.5)
RESHAKE_MODES = ("same grasp", "regrasp")


def _ds(ss: int, key: str, source: str, arm: str, container: str, masses: list[float], positions, n: int,
        purpose: str, shakes: int = 1) -> Dataset:
    sensors = ["markers"] if arm == "camera" else ["gauges"]
    return Dataset(f"s{ss}_{key}", key, ss, arm, container, masses, positions, n, dataset_seed(ss, key),
                   sensors, {}, purpose, "memory" if shakes > 1 else source, shakes)


def _coverage(ro: Readout, trials, labels, candidates: Sequence[str] | None = None) -> dict[str, Any]:
    """Coverage per level, set size and accuracy of a calibrated readout on labelled test trials."""
    dec = ro.decode(ro.predict(trials), candidates)
    key = ro.scheme.resolve
    truth = [key(l) for l in labels]
    idx = [dec.candidates.index(t) for t in truth]
    cal = ro.calibration
    out = {"levels": list(LEVELS), "coverage": [], "set_size": []}
    for lv in LEVELS:
        c, s = cal.coverage(dec.distances, idx, lv)
        out["coverage"].append(c)
        out["set_size"].append(s)
    out["accuracy"] = float(np.mean([a == b for a, b in zip(dec.labels, truth)]))
    out["confidence"] = float(np.mean(cal.confidence(dec.distances)))
    out["n"] = len(trials)
    return out


def _flagged(ro: Readout, trials) -> float:
    """The share of windows the readout's OOD flag raises."""
    return float(np.mean(ro.novelty.is_ood(ro.summary_of(trials, check_length=False))))


def _anytime(train, test, candidates: Sequence[str]) -> dict[str, Any]:
    """Anytime decoding on the bar: a ladder trained (LOO-calibrated) on ``train``, decisions on
    ``test`` per confidence threshold, beside the fixed full window."""
    lad = Ladder.train(train.trials, train.labels, "bar", LADDER_WINDOWS, leave_one_out, level=LEVEL,
                       candidates=list(candidates))
    key = lad.readouts[0].scheme.resolve
    truth = [key(l) for l in test.labels]
    rungs = [list(lad.iter_rungs(t, candidates)) for t in test.trials]
    out: dict[str, Any] = {"windows": list(LADDER_WINDOWS), "n": len(truth),
                           "fixed_accuracy": float(np.mean([r[-1].label == t for r, t in zip(rungs, truth)])),
                           "rung_accuracy": [float(np.mean([r[k].label == t for r, t in zip(rungs, truth)]))
                                             for k in range(len(LADDER_WINDOWS))],
                           "sweep": []}
    for thr in ANYTIME_SWEEP:
        picks = [first_decision(r, thr)[0] for r in rungs]
        out["sweep"].append({"threshold": thr,
                             "accuracy": float(np.mean([p.label == t for p, t in zip(picks, truth)])),
                             "median_decision_s": float(np.median([p.window_s for p in picks])),
                             "mean_decision_s": float(np.mean([p.window_s for p in picks]))})
    return out


def _regrasp_partners(truth: Sequence[str], shakes: int) -> list[list[int]]:
    """Per trial, the trials whose first shakes a re-grasping sequencer would make: itself, then
    the next trials of the same label (cyclic), i.e. new grasps of the same object."""
    out = []
    for i, t in enumerate(truth):
        same = [j for j, u in enumerate(truth) if u == t]
        k = same.index(i)
        out.append([same[(k + m) % len(same)] for m in range(min(shakes, len(same)))])
    return out


def _reshake(ro: Readout, shake_trials: Sequence[Sequence[Any]], labels, candidates: Sequence[str] | None = None
             ) -> dict[str, Any]:
    """Re-shake when unsure on grasps shaken ``len(shake_trials)`` times (module text)."""
    outputs = [ro.predict(trials) for trials in shake_trials]
    decs = [ro.decode(y, candidates) for y in outputs]
    cands = list(decs[0].candidates)
    key = ro.scheme.resolve
    truth = [key(l) for l in labels]
    P = [ro.calibration.p_values(d.distances) for d in decs]   # per shake (N, C)
    D = [d.distances for d in decs]
    n, K = len(truth), len(decs)
    sequences = {"same grasp": [[(k, i) for k in range(K)] for i in range(n)],
                 "regrasp": [[(0, j) for j in part] for part in _regrasp_partners(truth, K)]}
    out: dict[str, Any] = {"n": n, "max_shakes": K, "candidates": cands,
                           "single_accuracy": float(np.mean([decs[0].labels[i] == truth[i] for i in range(n)])),
                           "modes": {}}
    for mode, seqs in sequences.items():
        rows = []
        for er in RESHAKE_SWEEP:
            picks = [decide_by_reshaking(cands, [P[k][i] for k, i in seq], er, len(seq),
                                         [D[k][i] for k, i in seq]) for seq in seqs]
            rows.append({"error_rate": er,
                         "accuracy": float(np.mean([p.label == t for p, t in zip(picks, truth)])),
                         "mean_shakes": float(np.mean([p.shakes for p in picks])),
                         "accepted_wrong": float(np.mean([p.confident(er) and p.label != t
                                                          for p, t in zip(picks, truth)]))})
        full = [fuse(cands, [P[k][i] for k, i in seq], [D[k][i] for k, i in seq])
                for seq in seqs]   # the fixed-K reference: every shake fused
        short = [decide_by_reshaking(cands, [P[k][i] for k, i in seq], RESHAKE_ERROR_RATE,
                                     min(RESHAKE_MAX_SHORT, len(seq)), [D[k][i] for k, i in seq]) for seq in seqs]
        out["modes"][mode] = {"sweep": rows,
                              "all_shakes_accuracy": float(np.mean([p.label == t for p, t in zip(full, truth)])),
                              "all_shakes": int(min(len(q) for q in seqs)),
                              "short": {"max_shakes": RESHAKE_MAX_SHORT, "error_rate": RESHAKE_ERROR_RATE,
                                        "accuracy": float(np.mean([p.label == t for p, t in zip(short, truth)])),
                                        "mean_shakes": float(np.mean([p.shakes for p in short])),
                                        "accepted_wrong": float(np.mean([p.confident(RESHAKE_ERROR_RATE) and
                                                                         p.label != t for p, t in zip(short, truth)]))}}
    # the grasp's share of the output's variance: residuals to the true target, shakes of one grasp
    Y = np.stack(outputs, axis=1)                       # (N, K, k)
    R = Y - ro.scheme.targets_for(truth)[:, None, :]
    within = float(np.mean(np.sum(R.var(axis=1, ddof=1), axis=-1)))
    total = float(np.sum(R.reshape(-1, R.shape[-1]).var(axis=0, ddof=1)))
    out["grasp_share"] = 1.0 - within / total if total > 0 else float("nan")
    return out


def run(gen: Generator, ss: int, source: str, per_class: dict[str, int], masses: Sequence[float],
        t2_n: int, t3: tuple[int, int]) -> dict[str, Any]:
    """The confidence measurements of one seed set (see the module text)."""
    out: dict[str, Any] = {"coverage": {}, "ood": {}}
    ood_mass = 40.0 if 40.0 in masses else float(masses[0])   # the OOD flag of the Task I readout

    def load(ds: Dataset, sensing: str):
        return gen.take(ds, [sensing])[0][sensing]

    def load_shakes(ds: Dataset, sensing: str):
        return [shake[sensing] for shake in gen.take(ds, [sensing])]

    reshake_mass = 20.0 if 20.0 in masses else float(masses[-1])   # Task I's hardest mass
    out["reshake"] = {}

    for sensing in ("bending", "camera"):
        for m in masses:
            n = per_class[sensing]
            tr = load(_ds(ss, f"conf_{sensing}_{m:g}g_train", source, sensing, "cross", [m], None, n,
                          f"confidence: Task I {sensing} {m:g} g, calibration"), sensing)
            te = load(_ds(ss, f"conf_{sensing}_{m:g}g_test", source, sensing, "cross", [m], None, n,
                          f"confidence: Task I {sensing} {m:g} g, test"), sensing)
            res = balanced_loo(tr.trials, tr.labels, "cross", representation="raw")
            ro = Readout("raw").fit_labels(tr.trials, tr.labels, "cross").calibrate(tr.trials, res, level=LEVEL)
            out["coverage"][f"task1_{sensing}_{m:g}"] = _coverage(ro, te.trials, te.labels)
            if sensing == "bending" and m == reshake_mass:
                shakes = load_shakes(_ds(ss, "reshake_task1_bending", source, sensing, "cross", [m], None, n,
                                         f"re-shake: Task I {sensing} {m:g} g, {RESHAKE_MAX} shakes per grasp",
                                         RESHAKE_MAX), sensing)
                out["reshake"][f"task1_{sensing}_{m:g}"] = _reshake(ro, [x.trials for x in shakes], shakes[0].labels)
            if sensing == "bending" and m == ood_mass:
                ood = {f"in distribution ({m:g} g)": _flagged(ro, te.trials)}
                for other in [x for x in (0.0, 20.0, 40.0, 100.0) if x != m]:
                    ex = load(_ds(ss, f"ood_cross_{other:g}g", source, "bending", "cross", [other], None, 5,
                                  f"OOD: cross {other:g} g against the {m:g} g readout"), "bending")
                    ood["no payload (0 g)" if other == 0 else f"{other:g} g"] = _flagged(ro, ex.trials)
                bar = load(_ds(ss, "ood_bar_for_cross", source, "bending", "bar", [60.0], ["-3", "0", "+3"], 7,
                               "OOD: bar windows against the cross readout"), "bending")
                ood["wrong container (bar)"] = _flagged(ro, bar.trials)
                out["ood"]["task1_bending"] = {"trained_mass_g": m, "flagged": ood}
    n = t2_n
    tr = load(_ds(ss, "conf_bar_train", source, "bending", "bar", [60.0], TASK2_CANDIDATES, n,
                  "confidence: bar -3/-2/+2/+3, calibration"), "bending")
    te = load(_ds(ss, "conf_bar_test", source, "bending", "bar", [60.0], TASK2_CANDIDATES, n,
                  "confidence: bar -3/-2/+2/+3, test"), "bending")
    res = leave_one_out(tr.trials, tr.labels, "bar", representation="summary", candidates=TASK2_CANDIDATES)
    ro = Readout("summary").fit_labels(tr.trials, tr.labels, "bar").calibrate(tr.trials, res, level=LEVEL)
    out["coverage"]["bar_pm2_pm3"] = _coverage(ro, te.trials, te.labels, TASK2_CANDIDATES)
    out["anytime"] = {"task2": _anytime(tr, te, TASK2_CANDIDATES)}
    # Task III: calibrated on the +-3 LOO, applied to the unseen +4 (extrapolation)
    n_train, n_test = t3
    tr = load(_ds(ss, "conf_task3_train", source, "bending", "bar", [60.0], ["-3", "+3"], n_train,
                  "confidence: Task III training (+-3)"), "bending")
    te = load(_ds(ss, "conf_task3_test", source, "bending", "bar", [60.0], ["+4", "-3", "+3"], n_test,
                  "confidence: Task III test (+4, and +-3)"), "bending")
    cells = list(BAR_LABELS)
    res = leave_one_out(tr.trials, tr.labels, "bar", representation="summary", candidates=cells)
    ro = Readout("summary").fit_labels(tr.trials, tr.labels, "bar").calibrate(tr.trials, res, level=LEVEL)
    key = ro.scheme.resolve
    plus4 = [t for t, l in zip(te.trials, te.labels) if key(l) == "+4"]
    pm3 = [t for t, l in zip(te.trials, te.labels) if key(l) != "+4"]
    out["coverage"]["task3_plus4"] = _coverage(ro, plus4, ["+4"] * len(plus4), cells)
    out["anytime"]["task3"] = _anytime(tr, te, cells)
    shakes = load_shakes(_ds(ss, "reshake_task3", source, "bending", "bar", [60.0], ["+4", "-3", "+3"], n_test,
                             f"re-shake: Task III test (+4, and +-3), {RESHAKE_MAX} shakes per grasp", RESHAKE_MAX),
                         "bending")
    out["reshake"]["task3"] = _reshake(ro, [x.trials for x in shakes], shakes[0].labels, cells)
    ood = {"in distribution (+-3)": _flagged(ro, pm3), "unseen offset +4": _flagged(ro, plus4)}
    for name, m, pos in (("no payload (0 g)", 0.0, ["0"]), ("120 g", 120.0, ["-3", "+3"]),
                         ("30 g", 30.0, ["-3", "+3"])):
        ex = load(_ds(ss, f"ood_bar_{m:g}g", source, "bending", "bar", [m], pos, 5,
                      f"OOD: bar {m:g} g against the +-3 readout"), "bending")
        ood[name] = _flagged(ro, ex.trials)
    cross = load(_ds(ss, "ood_cross_for_bar", source, "bending", "cross", [60.0], None, 3,
                     "OOD: cross windows against the bar readout"), "bending")
    ood["wrong container (cross)"] = _flagged(ro, cross.trials)
    out["ood"]["task3_bar"] = {"trained_mass_g": 60.0, "flagged": ood}
    return out

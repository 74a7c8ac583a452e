"""Beyond the paper (issue 15): a readout on a rig that drifts over hours of use.

The simulated rig ages (``SimParams.drift``, docs/simulation.md "Drift"): the creases relax (the
modules' stiffness falls by up to 15 % with a 3 h time constant), each bending sensor's zero
drifts (0.06 V/h std per channel) and one gauge is re-mounted at hour 5 (gain x 0.8, zero
+ 0.4 V). Per seed set, on datasets of their own (slots 100..179), a readout trained at hour 0 is
tested on new trials at hours 0, 1, 2, 3, 4, 6 and 8:

* **frozen**: the hour-0 readout as it is;
* **updated, k per hour**: at every test hour after 0, the readout of the previous hour plus k
  new labelled trials of that hour (``Readout.update``, the exact refit from its moments; the
  positions taken in turn), for k = 2, 5, 10, and for k = 5 with forgetting 0.9 per update
  (stated before the measurement, not tuned);
* **full refit**: a readout trained on a whole new training set at that hour (the bound).

Task I 40 g (bending, raw readout, 20 trials per position to train, 10 to test) and Task II's
bar at -3, -2, +2, +3 (summary readout, 6 per offset to train and to test, nearest of the four).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from s2l_inference.core import Readout

from .datasets import Dataset, Generator
from .seed_sets import DRIFT_HOURS as HOURS, DRIFT_TASKS, dataset_seed
from .targets import TASK2_CANDIDATES

UPDATE_K = (2, 5, 10)
#: the one curve with forgetting: (k, factor)
FORGETTING_CURVE = (5, 0.9)
#: per task: container, payload, positions, representation, scheme, candidates, train / test
#: trials per position, pool trials per position per hour
TASKS = {
    "task1_40g": ("cross", 40.0, None, "raw", "cross", None, 20, 10, 3),
    "task2_bar": ("bar", 60.0, list(TASK2_CANDIDATES), "summary", "bar", list(TASK2_CANDIDATES), 6, 6, 3),
}
assert tuple(TASKS) == DRIFT_TASKS   # the seed sets' slots are per task


def _ds(ss: int, key: str, task: str, n: int, hours: float, purpose: str) -> Dataset:
    container, mass, positions, *_ = TASKS[task]
    return Dataset(f"s{ss}_{key}", key, ss, "bending", container, [mass], positions, n, dataset_seed(ss, key),
                   ["gauges"], {}, purpose, "memory", session_h=hours)


def _trials(gen: Generator, ds: Dataset):
    ex = gen.take(ds, ["bending"])[0]["bending"]
    return ex.trials, ex.labels


def _accuracy(ro: Readout, trials, labels, candidates) -> float:
    dec = ro.predict_labels(trials, candidates)
    truth = ro.scheme.resolve_all(labels)
    return float(np.mean([p == t for p, t in zip(dec.labels, truth)]))


#: a --quick run: trials per position to train / test, new trials per hour, the hours
QUICK = (3, 2, 2, (0.0, 8.0))


def run(gen: Generator, ss: int, quick: bool = False) -> dict[str, Any]:
    """The drift measurements of one seed set (module text).

    Args:
        gen: the report's dataset generator.
        ss: the seed set.
        quick: the small sizes of ``s2l-paper --quick`` (:data:`QUICK`).

    Returns:
        ``{task: {"hours": [...], "curves": {name: [accuracy per hour]}}}``.
    """
    out: dict[str, Any] = {}
    for task, (_c, _m, _p, rep, scheme, cands, n_train, n_test, n_pool) in TASKS.items():
        hours = HOURS
        if quick:
            n_train, n_test, n_pool, hours = QUICK
        trials, labels = _trials(gen, _ds(ss, f"drift_{task}_train", task, n_train, 0.0,
                                          f"drift: {task} training at hour 0"))
        frozen = Readout(rep).fit_labels(trials, labels, scheme)
        names = ["frozen"] + [f"updated k={k}" for k in UPDATE_K] + \
            [f"updated k={FORGETTING_CURVE[0]}, forgetting {FORGETTING_CURVE[1]:g}", "full refit"]
        curves: dict[str, list[float]] = {n: [] for n in names}
        updated = {n: frozen for n in names[1:-1]}
        for h in hours:
            test = _trials(gen, _ds(ss, f"drift_{task}_test_h{h:g}", task, n_test, h, f"drift: {task} test at {h:g} h"))
            if h > 0:
                pool = _trials(gen, _ds(ss, f"drift_{task}_pool_h{h:g}", task, n_pool, h,
                                        f"drift: {task} new labelled trials at {h:g} h"))
                for k in UPDATE_K:   # (a quick run's pool may hold fewer than k)
                    name = f"updated k={k}"
                    updated[name] = updated[name].update_labels(pool[0][:k], pool[1][:k])
                k, g = FORGETTING_CURVE
                name = names[-2]
                updated[name] = updated[name].update_labels(pool[0][:k], pool[1][:k], forgetting=g)
                refit = Readout(rep).fit_labels(*_trials(gen, _ds(ss, f"drift_{task}_refit_h{h:g}", task, n_train, h,
                                                                  f"drift: {task} full retraining at {h:g} h")),
                                                scheme)
            else:
                refit = frozen
            curves["frozen"].append(_accuracy(frozen, *test, cands))
            for name, ro in updated.items():
                curves[name].append(_accuracy(ro, *test, cands))
            curves["full refit"].append(_accuracy(refit, *test, cands))
        out[task] = {"hours": list(hours), "curves": curves, "representation": rep, "n_test": len(test[0])}
    return out


__all__ = ["FORGETTING_CURVE", "HOURS", "TASKS", "UPDATE_K", "run"]

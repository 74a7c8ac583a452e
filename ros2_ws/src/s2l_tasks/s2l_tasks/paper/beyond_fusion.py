"""Beyond the paper (issue 15): camera markers and bending gauges fused, against each alone.

The paper reads the bending arm with its gauges and the camera arm with its markers; the
simulated bending arm carries the 19 markers too (the same camera looks at it), so one trial
gives both streams and the core fuses them (docs/readout.md, "Fusion": the summary concatenates
each stream's xi at its own rate; raw resamples the 1 kHz gauges onto the 30 Hz camera frames by
boxcar means and concatenates the channels). Per seed set, on datasets of their own (slots
88-90), with the paper's protocols and lambda = 0 (nothing tuned):

* Task I 20 g (cross, four positions): balanced LOO, raw and summary;
* the bar at -3, -2, +2, +3 (Task II's offsets): LOO, summary and raw, nearest of the four;
* Task III: trained on -3/+3, tested on +4 among the nine cells (summary): exactly +4.

Each for bending alone, camera alone (markers of the bending arm, not the paper's camera arm)
and both.
"""

from __future__ import annotations

from typing import Any

from s2l_common.labels import BAR_LABELS
from s2l_inference.core import balanced_loo, leave_one_out, train_test_by_label

from .datasets import Dataset, Generator
from .seed_sets import dataset_seed
from .targets import TASK2_CANDIDATES

SENSINGS = ("bending", "camera", "both")
REPRESENTATIONS = ("raw", "summary")
TASK1_MASS_G = 20.0
BAR_MASS_G = 60.0


def _ds(ss: int, key: str, container: str, masses: list[float], positions, n: int, purpose: str) -> Dataset:
    # both streams of one trial exist only in memory here (load_trials reads "both" from bags too)
    return Dataset(f"s{ss}_{key}", key, ss, "bending", container, masses, positions, n, dataset_seed(ss, key),
                   ["gauges", "markers"], {}, purpose, "memory")


def _streams(gen: Generator, ds: Dataset) -> tuple[dict[str, list[Any]], list[Any]]:
    """The dataset's trials per sensing (fused: a (bending, camera) pair per trial) and labels."""
    x = gen.take(ds, ["bending", "camera"])[0]
    b, c = x["bending"], x["camera"]
    return {"bending": b.trials, "camera": c.trials, "both": list(zip(b.trials, c.trials))}, b.labels


def run(gen: Generator, ss: int, per_class: int, bar_n: int, t3: tuple[int, int]) -> dict[str, Any]:
    """The fused-sensing measurements of one seed set (see the module text).

    Args:
        gen: the report's dataset generator.
        ss: the seed set.
        per_class: Task I trials per position.
        bar_n: bar trials per offset (Task II).
        t3: Task III (training trials per side, +4 test trials).

    Returns:
        ``{case: {sensing: {representation: {"correct", "total"}}}}``.
    """
    out: dict[str, Any] = {}
    tr, labels = _streams(gen, _ds(ss, "fusion_task1_20g", "cross", [TASK1_MASS_G], None, per_class,
                                   "fused sensing: Task I 20 g, gauges + markers"))
    out["task1_20g"] = {s: {rep: _counts(balanced_loo(tr[s], labels, "cross", representation=rep))
                            for rep in REPRESENTATIONS} for s in SENSINGS}
    tr, labels = _streams(gen, _ds(ss, "fusion_bar", "bar", [BAR_MASS_G], TASK2_CANDIDATES, bar_n,
                                   "fused sensing: bar -3/-2/+2/+3, gauges + markers"))
    out["bar_pm2_pm3"] = {s: {rep: _counts(leave_one_out(tr[s], labels, "bar", representation=rep,
                                                         candidates=TASK2_CANDIDATES))
                              for rep in REPRESENTATIONS} for s in SENSINGS}
    n_train, n_test = t3
    a, la = _streams(gen, _ds(ss, "fusion_task3_train", "bar", [BAR_MASS_G], ["-3", "+3"], n_train,
                              "fused sensing: Task III training (+-3)"))
    b, lb = _streams(gen, _ds(ss, "fusion_task3_test", "bar", [BAR_MASS_G], ["+4"], n_test,
                              "fused sensing: Task III test (+4)"))
    out["task3_plus4"] = {s: {"summary": _counts(train_test_by_label(a[s] + b[s], list(la) + list(lb), "bar",
                                                                     ["-3", "+3"], ["+4"], representation="summary",
                                                                     candidates=list(BAR_LABELS)))}
                          for s in SENSINGS}
    return out


def _counts(res) -> dict[str, int]:
    return {"correct": int(res.correct), "total": int(res.total)}


__all__ = ["REPRESENTATIONS", "SENSINGS", "run"]

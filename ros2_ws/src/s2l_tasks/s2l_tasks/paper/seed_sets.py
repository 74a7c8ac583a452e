"""The seed sets ``s2l-paper`` is evaluated on, and the dataset seed of each dataset in them.

One *seed set* ``s`` produces every dataset of the report once (Task I per mass and sensing,
Task II, Task III, Fig. 6A, Fig. 6B, the live demo). Dataset seed = ``1000 * s + k`` with a
fixed slot ``k`` per dataset (:data:`DATASET_SLOTS`, 1..999), so no two datasets of any seed
sets share a seed. Seed sets are 1..899: every evaluation seed is then below
:data:`~.targets.TUNING_SEED_MIN` (900000), where ``s2l-sim calibrate`` tunes the simulator, so
no number of the report is measured on data the simulator was tuned on.
"""

from __future__ import annotations

from collections.abc import Sequence

from .targets import TUNING_SEED_MIN

SEED_SET_STRIDE = 1000             #: dataset seed = SEED_SET_STRIDE * seed set + slot
MAX_SEED_SET = TUNING_SEED_MIN // SEED_SET_STRIDE - 1   # 899: its seeds 899001..899999 stay below
DEFAULT_SEED_SETS = (1, 2, 3, 4, 5)
#: the target table is measured once more on this many further seed sets (paper/robustness.py)
ROBUSTNESS_SET_COUNT = 10
#: the robustness table's datasets take slots ROBUSTNESS_SLOT0 + k, k = the calibration's dataset
#: number (paper/calibrate.py: 0..99, the same design as the calibration on tuning seeds); the
#: slots lie above every slot of DATASET_SLOTS (a test checks), so no seed is shared
ROBUSTNESS_SLOT0 = 900
ROBUSTNESS_SLOTS = 100
TUNING_SEEDS_TEXT = f">= {TUNING_SEED_MIN} (s2l-sim calibrate)"

#: Task III repeated on this many more dataset pairs per seed set (its spread: paper/experiments.py)
TASK3_SPREAD_PAIRS = 6

#: the drift scenario's test hours and tasks (paper/beyond_drift.py), whose datasets get slots
#: 100 + i (hour-0 training) and 110 + 40 i + 10 j + m (task i, kind j, hour number m)
DRIFT_HOURS = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0)
DRIFT_TASKS = ("task1_40g", "task2_bar")
DRIFT_KINDS = ("test", "pool", "refit")

#: fixed slot k of every dataset (and of the live demo's RigSim seed) inside a seed set
DATASET_SLOTS: dict[str, int] = {
    "task1_bending_100g": 1, "task1_bending_40g": 2, "task1_bending_20g": 3,
    "task1_camera_100g": 4, "task1_camera_40g": 5, "task1_camera_20g": 6,
    "task2_pm2": 11, "task2_pm3": 12,
    "task3_train": 21, "task3_test": 22, "task3_demo": 23,
    "fig6a_train": 31, "fig6a_test": 32,
    "fig6b_bar": 41, "fig6b_cross40": 42,
    # beyond the paper (paper/beyond.py): confidence calibration / test sets and OOD windows
    **{f"conf_{s}_{m}g_{part}": 61 + 6 * i + 2 * j + k
       for i, s in enumerate(("bending", "camera")) for j, m in enumerate((100, 40, 20))
       for k, part in enumerate(("train", "test"))},
    "ood_cross_0g": 73, "ood_cross_20g": 74, "ood_cross_100g": 75, "ood_bar_for_cross": 76,
    "ood_cross_40g": 85,
    "conf_bar_train": 77, "conf_bar_test": 78, "conf_task3_train": 79, "conf_task3_test": 80,
    "ood_bar_0g": 81, "ood_bar_120g": 82, "ood_bar_30g": 83, "ood_cross_for_bar": 84,
    "reshake_task1_bending": 86, "reshake_task3": 87,
    # beyond the paper (paper/beyond_fusion.py): both sensings of one trial
    "fusion_task1_20g": 88, "fusion_bar": 89, "fusion_task3_train": 90, "fusion_task3_test": 91,
    # Task III's spread over more training/test pairs (slots 200 + 2k, 201 + 2k)
    **{f"task3_spread_{part}_{k}": 200 + 2 * k + j for k in range(TASK3_SPREAD_PAIRS)
       for j, part in enumerate(("train", "test"))},
    # beyond the paper (paper/beyond_drift.py): the rig after hours of use
    **{f"drift_{t}_train": 100 + i for i, t in enumerate(DRIFT_TASKS)},
    **{f"drift_{t}_{kind}_h{h:g}": 110 + 40 * i + 10 * j + m for i, t in enumerate(DRIFT_TASKS)
       for j, kind in enumerate(DRIFT_KINDS) for m, h in enumerate(DRIFT_HOURS)},
}


def check_seed_sets(seed_sets: Sequence[int]) -> list[int]:
    """The seed sets as a list, or ValueError saying what is wrong (range, duplicates)."""
    sets = [int(s) for s in seed_sets]
    if not sets:
        raise ValueError("give at least one seed set, e.g. --seed-sets 1 2 3 4 5")
    bad = [s for s in sets if not 1 <= s <= MAX_SEED_SET]
    if bad:
        raise ValueError(f"seed sets must be 1..{MAX_SEED_SET} (their dataset seeds "
                         f"{SEED_SET_STRIDE} * s + k must stay below the tuning seeds "
                         f"{TUNING_SEED_MIN}); got {bad}")
    dup = sorted({s for s in sets if sets.count(s) > 1})
    if dup:
        raise ValueError(f"seed set(s) {dup} given twice; every seed set counts once in the mean")
    return sets


def dataset_seed(seed_set: int, dataset: str) -> int:
    """Seed of ``dataset`` (a key of :data:`DATASET_SLOTS`) in ``seed_set``."""
    if dataset not in DATASET_SLOTS:
        raise KeyError(f"unknown dataset {dataset!r}; known: {sorted(DATASET_SLOTS)}")
    check_seed_sets([seed_set])
    return SEED_SET_STRIDE * int(seed_set) + DATASET_SLOTS[dataset]


def robustness_seed(seed_set: int, k: int) -> int:
    """Seed of the robustness table's dataset ``k`` in ``seed_set``.

    Args:
        seed_set: an evaluation seed set (1..899).
        k: the calibration's dataset number (:func:`.calibrate.tuning_seed` numbers them alike),
            0..ROBUSTNESS_SLOTS - 1.

    Returns:
        ``1000 * seed_set + ROBUSTNESS_SLOT0 + k``.

    Raises:
        ValueError: the seed set is out of range or k is not 0..ROBUSTNESS_SLOTS - 1.
    """
    check_seed_sets([seed_set])
    if not 0 <= int(k) < ROBUSTNESS_SLOTS:
        raise ValueError(f"robustness dataset number {k} is not 0..{ROBUSTNESS_SLOTS - 1}")
    return SEED_SET_STRIDE * int(seed_set) + ROBUSTNESS_SLOT0 + int(k)


def seed_table(seed_set: int) -> dict[str, int]:
    """Every dataset seed of one seed set."""
    return {name: dataset_seed(seed_set, name) for name in DATASET_SLOTS}


__all__ = ["SEED_SET_STRIDE", "MAX_SEED_SET", "DEFAULT_SEED_SETS", "ROBUSTNESS_SET_COUNT",
           "ROBUSTNESS_SLOT0", "ROBUSTNESS_SLOTS", "TUNING_SEEDS_TEXT", "DATASET_SLOTS",
           "check_seed_sets", "dataset_seed", "robustness_seed", "seed_table"]

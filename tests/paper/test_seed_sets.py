"""The seed sets of s2l-paper -> dataset seeds: never colliding, never among the tuning seeds."""
from __future__ import annotations

import pytest

from s2l_tasks.paper import seed_sets as T
from s2l_tasks.paper.targets import TUNING_SEED_MIN


def test_dataset_seeds_never_collide_and_stay_below_the_tuning_seeds():
    seen = {}
    for s in range(1, T.MAX_SEED_SET + 1):
        for name, seed in T.seed_table(s).items():
            assert seed not in seen, f"{name} of set {s} and {seen[seed]} share seed {seed}"
            assert 0 < seed < TUNING_SEED_MIN
            seen[seed] = (s, name)
    assert len(seen) == T.MAX_SEED_SET * len(T.DATASET_SLOTS)
    assert len(set(T.DATASET_SLOTS.values())) == len(T.DATASET_SLOTS)
    assert all(1 <= k < T.SEED_SET_STRIDE for k in T.DATASET_SLOTS.values())


def test_dataset_seed_formula_and_defaults():
    assert T.dataset_seed(1, "task1_bending_100g") == 1001
    assert T.dataset_seed(5, "fig6b_cross40") == 5042
    assert T.DEFAULT_SEED_SETS == (1, 2, 3, 4, 5)
    assert "900000" in T.TUNING_SEEDS_TEXT
    # the robustness table: the calibration's dataset numbers k (0..99) on evaluation seeds, in
    # slots above every dataset's, so no robustness seed is any dataset's seed
    assert T.ROBUSTNESS_SET_COUNT == 10
    assert T.robustness_seed(6, 0) == 6900 and T.robustness_seed(15, 56) == 15956
    assert max(T.DATASET_SLOTS.values()) < T.ROBUSTNESS_SLOT0
    assert T.ROBUSTNESS_SLOT0 + T.ROBUSTNESS_SLOTS <= T.SEED_SET_STRIDE
    assert T.robustness_seed(T.MAX_SEED_SET, T.ROBUSTNESS_SLOTS - 1) < TUNING_SEED_MIN
    for bad in ((6, 100), (6, -1), (0, 0), (900, 0)):
        with pytest.raises(ValueError):
            T.robustness_seed(*bad)


@pytest.mark.parametrize("bad, msg", [([], "at least one"), ([0], "1..899"), ([900], "1..899"),
                                      ([1, 2, 1], "given twice")])
def test_bad_seed_sets_are_refused_with_the_reason(bad, msg):
    with pytest.raises(ValueError, match=msg):
        T.check_seed_sets(bad)


def test_unknown_dataset_key_is_an_error():
    with pytest.raises(KeyError, match="unknown dataset"):
        T.dataset_seed(1, "task9")

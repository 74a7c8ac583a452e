"""The target table once more, on seed sets of its own: how firm each row's verdict is.

``make paper`` judges every row on its evaluation seed sets (default 1..5) through the full
pipeline. A mean over five seed sets still moves with the seed sets (the standard error is about
std / sqrt(5)), so a row close to its threshold can be met on one group of seed sets and missed on
another. This module measures the same table with the calibration's in-memory design
(:func:`.calibrate.table_metrics`: the same dataset sizes, windows and protocols as the report)
on further evaluation seed sets (by default the ten after the largest evaluation seed set;
dataset seeds ``1000 * s + 900 + k``, below the tuning seeds and unused by any other dataset), so
that each row gets a second verdict on twice the seed sets and the count of seed sets in which it
is met on its own. The datasets are full size even in a ``--quick`` run (the calibration's design
has no quick variant).

Plain numbers in, plain numbers out: nothing is tuned here and nothing is written.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from .calibrate import table_metrics, with_settings
from .seed_sets import check_seed_sets, robustness_seed
from .targets import ROWS, mean_metrics


def robustness_table(seed_sets: Sequence[int], progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The target table of the calibrated defaults on ``seed_sets``.

    Args:
        seed_sets: evaluation seed sets (1..899), none of them among the report's own.
        progress: called with a line after each seed set.

    Returns:
        ``{"seed_sets", "rows", "per_set"}``: per row its key (the report's row key), name, paper,
        target, the value and verdict on the mean over the seed sets (``value``, ``met``) and in
        how many seed sets it is met alone (``met_sets``); ``per_set`` the metrics of each seed set.

    Raises:
        ValueError: a seed set out of range or given twice.
    """
    sets = check_seed_sets(seed_sets)
    pb, pc = with_settings({})
    per_set = table_metrics(pb, pc, sets, progress=progress, seed_of=robustness_seed)
    mean = mean_metrics(per_set)
    rows = [{"key": r.key, "name": r.name, "paper": r.paper, "target": r.target, "value": r.value(mean),
             "met": bool(r.met(mean)), "met_sets": int(sum(r.met(m) for m in per_set))} for r in ROWS]
    return {"seed_sets": sets, "rows": rows, "per_set": per_set}


__all__ = ["robustness_table"]

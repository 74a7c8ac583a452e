"""``s2l-paper --out DIR [--quick] [--seed-sets S...]``: the paper's experiments on the simulated rig.

Every result is measured on several *seed sets* (default 1..5, :mod:`.seed_sets`): one seed
set generates every dataset of the report once, with its own dataset seeds (1000 * s + k), none of
them among the seeds the simulator was tuned on (>= 900000, ``s2l-sim calibrate``). Each row of
the issue-10 target table is reported as mean +- std over the seed sets with the per-seed values,
the paper's number, the target and met / not met.

Datasets are simulated by the rig's own code. The first seed set (``--bag-sets``) goes the way
recorded data goes: ``s2l_drivers.sim.dataset.generate_bag`` (``s2l-sim generate``) writes a
rosbag2 MCAP bag, ``s2l_inference.offline.bag_trials`` cuts it; the other seed sets are
simulated with the same ``BatchSimulator`` and cut in memory by the same rules (:mod:`.datasets`;
identical trials, tested), which is ~5x faster. The experiments are :mod:`.experiments`, the
judged rows and findings :mod:`.findings`, the figures :mod:`.figures`, the README
:mod:`.report`. Nothing is tuned here.

Writes ``DIR/README.md`` (summary table, then paper vs simulation per experiment, findings, the
datasets, the run log), PNG figures, ``DIR/results.json`` (every number) and
``DIR/datasets/<name>.yaml`` (seed, trial table and complete parameter set of every dataset).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from s2l_common.plain import jsonable

from .datasets import Generator
from .experiments import CONFIGS, bar_signal_diagnosis, log, run_seed_set, seed_set_results
from .figures import figures
from .findings import findings, summary_rows
from .judging import RowResult
from .report import summary_table, write_readme
from .robustness import robustness_table
from .seed_sets import (
    DEFAULT_SEED_SETS,
    MAX_SEED_SET,
    ROBUSTNESS_SET_COUNT,
    SEED_SET_STRIDE,
    TUNING_SEEDS_TEXT,
    check_seed_sets,
)


def _sources(seed_sets: Sequence[int], bag_sets: int) -> dict[int, str]:
    """Seed set -> "bags" for the first ``bag_sets`` seed sets, "memory" for the others."""
    if bag_sets < 0:
        raise ValueError(f"--bag-sets must be >= 0, got {bag_sets}")
    return {s: ("bags" if i < bag_sets else "memory") for i, s in enumerate(seed_sets)}


def default_robustness_sets(seed_sets: Sequence[int]) -> list[int]:
    """The robustness table's default seed sets.

    Args:
        seed_sets: the evaluation seed sets.

    Returns:
        ROBUSTNESS_SET_COUNT seed sets not among ``seed_sets``: those after the largest of them
        (6..15 for the default 1..5), topped up from 1 upward where they would pass
        MAX_SEED_SET (fewer only if fewer are free).
    """
    used, top = set(seed_sets), max(seed_sets)
    order = itertools.chain(range(top + 1, MAX_SEED_SET + 1), range(1, top))
    return list(itertools.islice((s for s in order if s not in used), ROBUSTNESS_SET_COUNT))


def _robustness_sets(seed_sets: Sequence[int], robustness_sets: Sequence[int]) -> list[int]:
    """The robustness table's seed sets, checked.

    Args:
        seed_sets: the evaluation seed sets.
        robustness_sets: the requested robustness seed sets (empty: none).

    Returns:
        The robustness seed sets as a list.

    Raises:
        ValueError: naming --robustness-seed-sets: a set out of range, given twice or also an
            evaluation seed set.
    """
    if not len(robustness_sets):
        return []
    try:
        sets = check_seed_sets(robustness_sets)
    except ValueError as exc:
        raise ValueError(f"--robustness-seed-sets: {exc}") from None
    both = sorted(set(sets) & set(seed_sets))
    if both:
        free = " ".join(map(str, default_robustness_sets(seed_sets)))
        raise ValueError(f"--robustness-seed-sets: {both} are also evaluation seed sets; the robustness table "
                         f"needs seed sets of its own (e.g. --robustness-seed-sets {free})")
    return sets


def run(out: Path, quick: bool, seed_sets: Sequence[int] = DEFAULT_SEED_SETS, keep_data: Path | None = None,
        progress: bool = True, command: str = "s2l-paper", bag_sets: int = 1,
        robustness_sets: Sequence[int] | None = None) -> dict[str, Any]:
    """The whole report into ``out``; returns everything that results.json holds.

    ``robustness_sets``: seed sets of the robustness table (:mod:`.robustness`); None = the
    default (:func:`default_robustness_sets`: 6..15 for 1..5; none for a --quick run), empty =
    no robustness table.
    """
    t0 = time.perf_counter()
    seed_sets = check_seed_sets(seed_sets)
    sources = _sources(seed_sets, bag_sets)
    if robustness_sets is None:
        robustness_sets = () if quick else default_robustness_sets(seed_sets)
    robustness_sets = _robustness_sets(seed_sets, robustness_sets)
    out.mkdir(parents=True, exist_ok=True)
    for old in list(out.glob("*.png")) + list((out / "datasets").glob("*.yaml")):
        old.unlink()
    log.reset()
    work_ctx = None
    if keep_data is not None:
        if keep_data.exists():
            raise SystemExit(f"s2l-paper: --keep-data {keep_data} already exists; choose a new folder")
        workdir = keep_data
        workdir.mkdir(parents=True)
    else:
        work_ctx = tempfile.TemporaryDirectory(prefix="s2l-paper-")
        workdir = Path(work_ctx.name)
    gen = Generator(workdir, out, progress, log=log)
    cfg = CONFIGS["quick" if quick else "full"]
    try:
        log(f"start: {'quick' if quick else 'full'} run, evaluation seed sets {seed_sets} "
            f"(bags: {[s for s in seed_sets if sources[s] == 'bags']}), tuning seeds {TUNING_SEEDS_TEXT}, "
            f"bags in {workdir}")
        res: dict[str, Any] = {"quick": quick, "seed_sets": seed_sets, "tuning_seeds": TUNING_SEEDS_TEXT,
                               "sources": {str(s): v for s, v in sources.items()}, "sets": {}}
        for ss in seed_sets:
            res["sets"][str(ss)] = run_seed_set(gen, ss, sources[ss], cfg)
        sets = seed_set_results(res)
        res["rows"] = [r.to_dict() for r in summary_rows(sets)]
        if robustness_sets:
            log(f"robustness: the target table on seed sets {robustness_sets}")
            res["robustness"] = robustness_table(robustness_sets, progress=log)
        res["bar_diagnosis"] = bar_signal_diagnosis()
        res["findings"] = findings(res)
        figs = figures(res, out)
        log(f"figures: {', '.join(figs.values())}")
        wall = time.perf_counter() - t0
        log(f"done in {wall:.1f} s")
        res["datasets"] = [ds.describe() for ds in gen.datasets]
        res["meta"] = {"command": command, "wall_s": wall, "seed_sets": seed_sets, "quick": quick,
                       "tuning_seeds": TUNING_SEEDS_TEXT,
                       "machine": f"{os.cpu_count()} cores, {platform.machine()}, {platform.system()}"}
        write_readme(res, figs, gen.datasets, out, res["meta"], log.lines)
        (out / "results.json").write_text(json.dumps(jsonable(res), indent=1))
    finally:
        if work_ctx is not None:
            work_ctx.cleanup()
    return res


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="s2l-paper", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="report folder (README.md, PNGs, results.json, datasets/)")
    ap.add_argument("--quick", action="store_true", help="few trials per dataset (a smoke test, seconds)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--seed-sets", type=int, nargs="+", metavar="S",
                   help=f"evaluation seed sets (default {' '.join(map(str, DEFAULT_SEED_SETS))}; "
                        f"1..{MAX_SEED_SET}, dataset seed = {SEED_SET_STRIDE} * S + k)")
    g.add_argument("--seed", type=int, help="shortcut for one seed set: --seed S = --seed-sets S")
    ap.add_argument("--bag-sets", type=int, default=1, metavar="N",
                    help="the first N seed sets go through rosbag2 bags and bag_trials, the others are "
                         "simulated in memory with identical results (default 1; more costs ~1 min each)")
    r = ap.add_mutually_exclusive_group()
    r.add_argument("--robustness-seed-sets", type=int, nargs="+", metavar="S",
                   help="the target table once more on these seed sets, not among --seed-sets, with the "
                        "calibration's full-size design (~8 s per seed set; default: the "
                        f"{ROBUSTNESS_SET_COUNT} after the largest evaluation seed set, 6..15 for the default; "
                        "none with --quick)")
    r.add_argument("--no-robustness", action="store_true", help="no robustness table")
    ap.add_argument("--keep-data", type=Path, help="keep the generated bags in this new folder")
    ap.add_argument("--no-progress", action="store_true", help="no tqdm bars (stage lines stay)")
    a = ap.parse_args(argv)
    seed_sets = [a.seed] if a.seed is not None else (a.seed_sets or list(DEFAULT_SEED_SETS))
    robustness_sets = [] if a.no_robustness else a.robustness_seed_sets
    try:
        check_seed_sets(seed_sets)
        _sources(seed_sets, a.bag_sets)
        if robustness_sets:
            _robustness_sets(seed_sets, robustness_sets)
    except ValueError as exc:
        ap.error(str(exc))
    args = sys.argv[1:] if argv is None else list(argv)
    command = "s2l-paper " + " ".join(args)
    res = run(Path(a.out), a.quick, seed_sets, a.keep_data, not a.no_progress, command, a.bag_sets,
              robustness_sets)
    rows = [RowResult(**r) for r in res["rows"]]
    print("\n".join(summary_table(rows)))
    print(f"\n{sum(r.met for r in rows)}/{len(rows)} rows met; seed sets {seed_sets}; "
          f"wall time {res['meta']['wall_s']:.0f} s; report in {a.out}/README.md")
    if "robustness" in res:
        rb = res["robustness"]
        print(f"robustness: {sum(r['met'] for r in rb['rows'])}/{len(rb['rows'])} rows met on seed sets "
              f"{rb['seed_sets']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

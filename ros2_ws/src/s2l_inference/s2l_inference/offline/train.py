"""``s2l-train BAG...``: bags -> trials -> a readout model file plus a JSON report.

    s2l-train data/task1_bend --mass 100 --representation raw --model task1.npz
    s2l-train data/task3_train data/task3_test --protocol train-test --train-labels -3 +3 \
        --test-labels +4 --model task3.npz
    s2l-train recorded/ --labels labels.csv --sensing both --window 2.5 --delay 0.1
    s2l-train --update task1.npz new_trials/ --model task1-week2.npz [--forget 0.9]

The trials are cut by :mod:`.bag_trials` (windows by the live engine's cutter, ``windows.py``);
validation and fitting are the readout core's (``s2l_inference.core``). The chosen protocol
measures the readout on held-out trials; the saved model is then fitted on all selected trials
(for ``train-test``: on the training-label trials), which is the model a live run would use. See
docs/offline.md.

``--update MODEL`` adds the labelled trials of the bags to an existing readout without its
training trials (``Readout.update``: the exact refit from the model's stored moments,
docs/readout.md "Updating"): the trials are cut as the model's were (its sensing, window and
delay), the parent's prequential accuracy on them is reported (how far the rig has drifted from
the model), and a new model file records its lineage; the parent is never overwritten.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import secrets
import sys
import tempfile
import time
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from s2l_common.bags.digest import sha256_file
from s2l_common.labels import label_value
from s2l_common.paths import free_path
from s2l_common.plain import jsonable

from ..core import (
    Readout,
    S2LError,
    ValidationResult,
    as_scheme,
    balanced_loo,
    kfold,
    leave_one_out,
    train_test_by_label,
)
from ..core._version import __version__
from ..core.anytime import Ladder
from ..core.confidence import DEFAULT_LEVEL
from ..core.errors import S2LConfigError
from ..core.novelty import DEFAULT_FALSE_ALARM
from .bag_trials import SENSINGS, Extraction, load_trials
from .update_names import update_path

PROTOCOLS = ("balanced-loo", "loo", "kfold", "train-test")


def default_scheme(extraction: Extraction) -> str:
    """The target scheme of the trials' container (cross -> "cross", bar -> "bar")."""
    containers = extraction.containers()
    if len(containers) != 1 or containers[0] not in ("cross", "bar"):
        raise S2LConfigError(
            f"cannot choose the target scheme from the container(s) {containers or ['unknown']} "
            "of the trials; pass --scheme cross, --scheme bar or --scheme FILE (custom targets)")
    return containers[0]


def default_protocol(scheme_name: str) -> str:
    """Balanced LOO for the cross (Task I), plain LOO otherwise (Task II)."""
    return "balanced-loo" if scheme_name == "cross" else "loo"


def run_protocol(trials: Sequence[Any], labels: Sequence[Any], scheme: Any, protocol: str, *,
                 representation: str = "summary", candidates: Sequence[Any] | None = None,
                 ridge: float = 0.0, k: int = 5, kfold_seed: int | None = None,
                 train_labels: Sequence[Any] | None = None,
                 test_labels: Sequence[Any] | None = None) -> ValidationResult:
    """One of the paper's protocols, by its CLI name, on already cut trials."""
    kw = dict(representation=representation, candidates=candidates, ridge=ridge)
    if protocol == "balanced-loo":
        return balanced_loo(trials, labels, scheme, **kw)
    if protocol == "loo":
        return leave_one_out(trials, labels, scheme, **kw)
    if protocol == "kfold":
        return kfold(trials, labels, scheme, k=k, seed=kfold_seed, **kw)
    if protocol == "train-test":
        if not train_labels or not test_labels:
            raise S2LConfigError("--protocol train-test needs --train-labels and --test-labels")
        return train_test_by_label(trials, labels, scheme, train_labels, test_labels, **kw)
    raise S2LConfigError(f"unknown protocol {protocol!r}; choose one of {', '.join(PROTOCOLS)}")


def result_report(res: ValidationResult, extraction: Extraction | None = None) -> dict[str, Any]:
    """ValidationResult.to_dict() plus regression statistics (and exact-cell accuracy for
    numeric targets), with each per-trial row joined to its bag record."""
    d = res.to_dict()
    d["regression"] = {l: {"true": r.true_value, "mean": r.mean, "std": r.std, "n": r.n}
                       for l, r in res.regression().items()}
    try:
        cell = res.exact_cell_accuracy()
        d["exact_cell_accuracy"] = {"correct": cell.correct, "total": cell.total,
                                    "accuracy": cell.accuracy, "cells": cell.cells.tolist()}
    except S2LError:   # targets that are not offsets on the bar's cell grid (e.g. the cross)
        d["exact_cell_accuracy"] = None
    if extraction is not None:
        for row in d["trials"]:
            rec = extraction.records[row["index"]]
            row.update(bag=rec["bag"], payload_mass_g=rec["payload_mass_g"])
    return d


def anytime_paths(model: Path, windows: Sequence[float], full_window_s: float) -> dict[float, Path]:
    """{window: file} of the anytime ladder beside ``model`` (``<stem>.anytime-<w>s.npz``).

    Raises:
        S2LConfigError: a window is not a positive number shorter than the full window.
    """
    out = {}
    for w in sorted(set(float(x) for x in windows)):
        if not (math.isfinite(w) and 0 < w < full_window_s):
            raise S2LConfigError(f"--anytime-windows: {w:g} s is not a window shorter than --window "
                                 f"{full_window_s:g} s; give e.g. 0.5 1 1.5 2 2.5")
        out[w] = model.with_name(f"{model.stem}.anytime-{w:g}s.npz")
    return out


def calibration_report(ro: Readout, res: ValidationResult) -> dict[str, Any]:
    """What the calibrated readout's confidence means, for the report: the conformal threshold,
    the held-out outputs' coverage and set size at the level, and the OOD threshold."""
    cal, nov = ro.calibration, ro.novelty
    true = [res.candidates.index(l) if l in res.candidates else -1 for l in res.labels]
    known = [i for i, t in enumerate(true) if t >= 0]
    cover, size = (cal.coverage(res.distances[known], [true[i] for i in known]) if known
                   else (math.nan, math.nan))
    return {"level": cal.level, "n_scores": cal.n, "threshold": cal.threshold(),
            "held_out_coverage": cover, "mean_set_size": size, "protocol": ro.calibration_protocol,
            "ood_false_alarm": nov.false_alarm, "ood_threshold": nov.threshold(),
            "ood_held_out_flagged": float(np.mean(nov.held_out > nov.threshold()))}


class _Progress:
    """tqdm on stderr (or nothing with --no-progress) for the bag reading, plus stage lines."""

    def __init__(self, enabled: bool, desc: str = "s2l-train: reading bags"):
        self.enabled = enabled
        self.bar = None
        self.desc = desc

    def messages(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm
            self.bar = tqdm(total=total or None, unit="msg", unit_scale=True, desc=self.desc,
                            file=sys.stderr, leave=True)
        self.bar.update(done - self.bar.n)

    def stage(self, text: str) -> None:
        self.close()
        if self.enabled:
            print(f"s2l-train: {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="s2l-train",
        description="Cut the trials of rosbag2 bags (recorded or from s2l-sim generate) at their "
                    "TrialEvents, validate a linear readout with one of the paper's protocols and "
                    "save the readout (model file) plus a JSON report.")
    ap.add_argument("bags", nargs="+", metavar="BAG", help="rosbag2 folder(s) (metadata.yaml + .mcap)")
    ap.add_argument("--model", "-o", help="model file to write (default: readout.npz; with --update: "
                                          "<name>.update<N>.npz beside the parent, N = its update count)")
    ap.add_argument("--report", help="JSON report to write (default: the model path with .json)")
    u = ap.add_argument_group("updating a readout (docs/readout.md, Updating)")
    u.add_argument("--update", metavar="MODEL",
                   help="add the bags' labelled trials to this readout (its moments; the exact refit) and "
                        "write a new model file; the trials are cut as the model's were")
    u.add_argument("--forget", type=float, default=1.0, metavar="G",
                   help="with --update: weigh the model's earlier trials by G in (0, 1] (drift; default 1: "
                        "keep everything, the exact refit on all trials)")
    g = ap.add_argument_group("trials")
    g.add_argument("--sensing", choices=SENSINGS,
                   help="bending gauges, camera markers, or both fused (default: bending; --update: the model's)")
    g.add_argument("--window", type=float, help="observation window [s] (default 3.0; --update: the model's)")
    g.add_argument("--delay", type=float, help="window start after SHAKE_END [s] (default 0; --update: the model's)")
    g.add_argument("--labels", metavar="FILE", help="label override file (CSV or YAML keyed by trial_id)")
    g.add_argument("--mass", type=float, nargs="+", metavar="G", help="use only trials with these payload masses [g]")
    g.add_argument("--select-labels", nargs="+", metavar="L", help="use only trials with these labels")
    g.add_argument("--camera-rate", type=float, metavar="HZ",
                   help="camera frame rate (default: measured from the frame stamps)")
    g.add_argument("--skip-bad-trials", action="store_true",
                   help="leave out trials with gaps, too short a recording or NaN samples (noted in the report)")
    r = ap.add_argument_group("readout and validation")
    r.add_argument("--representation", choices=("summary", "raw"), default="summary",
                   help="dynamic summary (default) or raw frames")
    r.add_argument("--ridge", type=float, default=0.0, help="ridge penalty (default 0 = the paper's OLS)")
    r.add_argument("--scheme", help="target scheme: cross, bar or a targets file (default: from the container)")
    r.add_argument("--candidates", nargs="+", metavar="L", help="labels to decode to (default: the labels present)")
    r.add_argument("--protocol", choices=PROTOCOLS,
                   help="default: balanced-loo for the cross, loo otherwise")
    r.add_argument("--k", type=int, default=5, help="k-fold: number of folds (default 5)")
    r.add_argument("--kfold-seed", type=int, help="k-fold: shuffle with this seed (default: contiguous folds)")
    r.add_argument("--train-labels", nargs="+", metavar="L", help="train-test: training labels")
    r.add_argument("--test-labels", nargs="+", metavar="L", help="train-test: test labels")
    c = ap.add_argument_group("confidence (docs/readout.md, Confidence)")
    c.add_argument("--confidence-level", type=float, default=DEFAULT_LEVEL, metavar="P",
                   help="coverage level of the prediction sets, calibrated on the protocol's held-out "
                        f"outputs (default {DEFAULT_LEVEL})")
    c.add_argument("--anytime-windows", type=float, nargs="+", metavar="S",
                   help="also train and calibrate readouts for these shorter windows [s] (e.g. 0.5 1 1.5 2 "
                        "2.5), written beside the model as <model>.anytime-<S>s.npz, for inference_node's "
                        "anytime_readouts (docs/readout.md, Anytime decoding)")
    c.add_argument("--ood-false-alarm", type=float, default=DEFAULT_FALSE_ALARM, metavar="A",
                   help="share of in-distribution windows the out-of-distribution flag may flag "
                        f"(default {DEFAULT_FALSE_ALARM})")
    ap.add_argument("--no-progress", action="store_true", help="no progress output on stderr")
    return ap


def _labels_arg(vals: Sequence[str] | None) -> list[Any] | None:
    return None if vals is None else [label_value(v) for v in vals]


def check_output(path: Path, option: str, example: str) -> None:
    """Refuse an output file that cannot be written, before anything is computed or written.

    Args:
        path: the file to write (it may exist: it is replaced).
        option: the command-line option that named it, for the message.
        example: a file name to suggest when ``path`` is a folder.

    Raises:
        S2LConfigError: ``path`` is a folder or not a regular file, its folder is missing or
            no folder, or no file can be created there (the OS's reason is named).
    """
    if path.is_dir():
        raise S2LConfigError(f"{option} {path} is a folder; give a file path, e.g. {path / example}")
    if path.exists() and not path.is_file():   # /dev/null and the like: never replace those
        raise S2LConfigError(f"{option} {path} is not a regular file; give a file path")
    folder = path.parent
    if not folder.exists():
        raise S2LConfigError(f"output folder {folder} does not exist; create it first")
    if not folder.is_dir():
        raise S2LConfigError(f"{option} {path}: {folder} is not a folder; give a path in a folder")
    try:   # the one reliable test (read-only mounts, ACLs, root): create a file there
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=folder)
    except OSError as exc:
        raise S2LConfigError(f"cannot write {option} {path} ({exc.strerror or exc}); choose a writable "
                             "path") from None
    os.close(fd)
    os.unlink(probe)


@contextmanager
def _staged(*paths: Path):
    """Temporary files beside ``paths``, renamed onto them together when the block succeeds and
    removed when it fails: a run never leaves one output without the other, nor a temporary.

    Raises:
        S2LConfigError: a file cannot be written (the disk filled up, the folder went away).
    """
    tmps: list[Path] = []
    try:
        for path in paths:
            # a name of our own, created exclusively (with the umask's mode, as a plain write)
            tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
            with open(tmp, "x"):
                tmps.append(tmp)
        yield tmps
        for tmp, path in zip(tmps, paths):
            os.replace(tmp, path)
    except OSError as exc:   # writability was checked at the start: something changed since
        raise S2LConfigError(f"cannot write {', '.join(map(str, paths))} ({exc}); nothing was "
                             "written") from None
    finally:
        for tmp in tmps:
            if tmp.exists():
                tmp.unlink()   # ours: made above


def train(a: argparse.Namespace, argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run s2l-train for parsed arguments; returns the report (also written to disk).

    Both outputs are checked to be writable before the bags are read and are put in place
    together at the end (written beside their paths, then renamed): a failed run leaves
    neither a model without its report nor a temporary file.
    """
    t_start = time.perf_counter()
    prog = _Progress(not a.no_progress)
    if a.forget != 1.0:
        raise S2LConfigError("--forget applies to --update (it weighs the updated model's earlier trials)")
    a.sensing = a.sensing or "bending"
    a.window = 3.0 if a.window is None else a.window
    a.delay = 0.0 if a.delay is None else a.delay
    model_path = Path(a.model or "readout.npz")
    report_path = Path(a.report) if a.report else model_path.with_suffix(".json")
    check_output(model_path, "--model", "readout.npz")
    check_output(report_path, "--report" if a.report else "--report (the model path with .json)",
                 "report.json")
    if model_path.absolute() == report_path.absolute():
        raise S2LConfigError(f"--model and --report are the same file {model_path}; give the report "
                             "another path")
    if a.window is not None and not (math.isfinite(a.window) and a.window > 0):
        raise S2LConfigError(f"--window must be a positive number of seconds, got {a.window}")
    for opt, v in (("--confidence-level", a.confidence_level), ("--ood-false-alarm", a.ood_false_alarm)):
        if not (math.isfinite(v) and 0 < v < 1):
            raise S2LConfigError(f"{opt} must be a number in (0, 1), e.g. 0.9 or 0.05; got {v:g}")
    ladder_paths = anytime_paths(model_path, a.anytime_windows or [], a.window if a.window is not None else math.inf)
    if ladder_paths and a.protocol == "train-test":
        raise S2LConfigError("--anytime-windows calibrates each window with a leave-one-out protocol; use "
                             "--protocol balanced-loo, loo or kfold")
    for path in ladder_paths.values():
        check_output(path, "--anytime-windows", "readout.anytime-1s.npz")
    try:
        ex = load_trials(a.bags, sensing=a.sensing, window_s=a.window, delay_s=a.delay,
                         label_file=a.labels, masses_g=a.mass, select_labels=_labels_arg(a.select_labels),
                         camera_rate=a.camera_rate, skip_bad=a.skip_bad_trials, progress=prog.messages)
    finally:
        prog.close()
    t_read = time.perf_counter()
    scheme_arg = a.scheme or default_scheme(ex)
    scheme = as_scheme(scheme_arg)
    protocol = a.protocol or default_protocol(scheme.name if scheme_arg in ("cross", "bar") else "")
    labels = ex.labels
    resolved = scheme.resolve_all(labels)
    by_label = {l: resolved.count(l) for l in scheme.labels if l in resolved}
    masses = sorted({r["payload_mass_g"] for r in ex.records if r["payload_mass_g"] is not None})
    prog.stage(f"{len(ex.trials)} trials from {len(ex.bags)} bag(s) "
               f"({', '.join(f'{l}: {n}' for l, n in by_label.items())}"
               f"; payload {', '.join(f'{m:g}' for m in masses) or '?'} g); {len(ex.skipped)} skipped")
    for s in ex.skipped:
        prog.stage(f"  skipped {s['trial_id']}: {s['reason']}")
    if len(masses) > 1 and a.mass is None:
        prog.stage(f"note: the trials mix payload masses {masses} g; use --mass to train on one")
    candidates = _labels_arg(a.candidates)
    prog.stage(f"validating: {protocol}, {a.representation}, scheme {scheme.name}, "
               f"{a.window:g} s window from SHAKE_END + {a.delay:g} s")
    res = run_protocol(ex.trials, labels, scheme, protocol, representation=a.representation,
                       candidates=candidates, ridge=a.ridge, k=a.k, kfold_seed=a.kfold_seed,
                       train_labels=_labels_arg(a.train_labels), test_labels=_labels_arg(a.test_labels))
    t_val = time.perf_counter()
    prog.stage(f"{res.counts} correct ({100 * res.accuracy:.1f} %), {res.n_folds} folds")
    if protocol == "train-test":
        train_set = set(scheme.resolve_all(_labels_arg(a.train_labels)))
        idx = [i for i, l in enumerate(resolved) if l in train_set]
    else:
        idx = list(range(len(ex.trials)))
    ro = Readout(a.representation, ridge=a.ridge)
    ro.fit_labels([ex.trials[i] for i in idx], [labels[i] for i in idx], scheme,
                  window=ex.window)
    # the protocol's held-out outputs calibrate the confidence; the training windows the OOD flag
    ro.calibrate([ex.trials[i] for i in idx], res, level=a.confidence_level, false_alarm=a.ood_false_alarm)
    cal = calibration_report(ro, res)
    ladder = None
    if ladder_paths:
        def rung_protocol(tr, lb, sc, representation, ridge):
            return run_protocol(tr, lb, sc, protocol, representation=representation, candidates=candidates,
                                ridge=ridge, k=a.k, kfold_seed=a.kfold_seed)
        ladder = Ladder.train([ex.trials[i] for i in idx], [labels[i] for i in idx], scheme, list(ladder_paths),
                              rung_protocol, delay_s=a.delay, representation=a.representation, ridge=a.ridge,
                              level=a.confidence_level, false_alarm=a.ood_false_alarm)
        prog.stage(f"anytime: readouts for {', '.join(f'{w:g}' for w in ladder_paths)} s windows")
    prog.stage(f"confidence: {100 * cal['level']:g} % sets within {cal['threshold']:.3g} of ybar "
               f"(mean size {cal['mean_set_size']:.2f} on the held-out outputs); OOD above "
               f"{cal['ood_threshold']:.3g} ({100 * cal['ood_false_alarm']:g} % false alarms)")
    with _staged(model_path, report_path, *ladder_paths.values()) as (model_tmp, report_tmp, *rung_tmps):
        ro.save(model_tmp)
        for rung, tmp in zip(ladder.readouts if ladder else (), rung_tmps):
            rung.save(tmp)
        t_fit = time.perf_counter()
        prog.stage(f"model ({len(idx)} training trials, {ro.n_features} features) -> {model_path}")
        label_file = None
        if a.labels:
            label_file = {"path": str(a.labels), "sha256": sha256_file(Path(a.labels))}
        report = {
            "tool": "s2l-train",
            "library_version": __version__,
            "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "command": ["s2l-train", *(argv if argv is not None else sys.argv[1:])],
            "bags": [vars(b) for b in ex.bags],
            "parameters": {
                "sensing": a.sensing, "representation": a.representation, "window_s": a.window,
                "delay_s": a.delay, "scheme": scheme.to_dict(), "candidates": list(res.candidates),
                "protocol": protocol, "ridge": a.ridge, "k": a.k if protocol == "kfold" else None,
                "kfold_seed": a.kfold_seed if protocol == "kfold" else None,
                "train_labels": a.train_labels, "test_labels": a.test_labels, "masses_g": a.mass,
                "select_labels": a.select_labels, "label_file": label_file,
                "skip_bad_trials": a.skip_bad_trials,
            },
            "streams": ex.streams(),
            "trials": {"n": len(ex.trials), "by_label": by_label, "payload_masses_g": masses,
                       "skipped": ex.skipped, "records": ex.records},
            "validation": result_report(res, ex),
            "calibration": cal,
            "anytime": [{"window_s": w, "path": str(path), "sha256": sha256_file(tmp)}
                        for (w, path), tmp in zip(ladder_paths.items(), rung_tmps)],
            "model": {"path": str(model_path), "sha256": sha256_file(model_tmp),
                      "n_training_trials": len(idx), "n_features": ro.n_features,
                      "train_data_sha256": ro.train_data_sha256},
            "timing_s": {"read": t_read - t_start, "validate": t_val - t_read, "fit_save": t_fit - t_val,
                         "total": time.perf_counter() - t_start},
        }
        report = jsonable(report)
        report_tmp.write_text(json.dumps(report, indent=1))
    if ladder_paths:
        prog.stage(f"anytime ladder -> {', '.join(map(str, ladder_paths.values()))} (inference_node "
                   f"anytime_readouts:=\"{','.join(map(str, ladder_paths.values()))}\")")
    prog.stage(f"report -> {report_path} ({report['timing_s']['total']:.2f} s)")
    return report


def _model_sensing(ro: Readout) -> str:
    """The --sensing of a readout's streams (bending, camera or both)."""
    names = [s.sensing for s in ro.layout]
    if names in (["bending"], ["camera"]):
        return names[0]
    if sorted(names) == ["bending", "camera"]:
        return "both"
    raise S2LConfigError(f"the model's streams {names} are not those s2l-train cuts (bending, camera, both)")


def update(a: argparse.Namespace, argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run ``s2l-train --update``: the parent readout plus the bags' labelled trials (module text).

    Returns:
        The report (also written to disk).

    Raises:
        S2LError: a parent without moments, options that contradict the parent, trials that do
            not fit it, an output that would overwrite the parent.
    """
    t_start = time.perf_counter()
    prog = _Progress(not a.no_progress, desc="s2l-train --update: reading bags")
    parent_path = Path(a.update)
    parent = Readout.load(parent_path)
    gen = len(parent.lineage) + 1
    # the default name never replaces a file: a second update of the same parent gets -2, ...
    model_path = Path(a.model) if a.model else free_path(update_path(parent_path, gen))
    report_path = Path(a.report) if a.report else model_path.with_suffix(".json")
    same = lambda x, y: x.resolve() == y.resolve()  # noqa: E731 - '..' and symlinks too
    for opt, path in (("--model", model_path), ("--report", report_path)):
        if same(path, parent_path):
            raise S2LConfigError(f"{opt} {path} is the model being updated; write the update to a new file "
                                 "(the parent stays as it is)")
    if same(model_path, report_path):
        raise S2LConfigError(f"--model and --report are the same file {model_path}; give the report another path")
    check_output(model_path, "--model", "readout.npz")
    check_output(report_path, "--report", "report.json")
    if not (math.isfinite(a.forget) and 0 < a.forget <= 1):
        raise S2LConfigError(f"--forget must be in (0, 1] (1 = keep every earlier trial), got {a.forget:g}")
    sensing = _model_sensing(parent)
    window = parent.window
    if window is None:
        raise S2LConfigError("the model does not record its window; retrain it with s2l-train to update it")
    for opt, given, own in (("--sensing", a.sensing, sensing), ("--window", a.window, window.window_s),
                            ("--delay", a.delay, window.delay_s)):
        if given is not None and given != own:
            raise S2LConfigError(f"{opt} {given} differs from the model's {own}: an update cuts the new trials "
                                 "as the model's were (leave the option out)")
    defaults = build_parser()
    for opt in ("representation", "ridge", "protocol", "scheme", "anytime_windows", "train_labels", "test_labels"):
        if getattr(a, opt) != defaults.get_default(opt):
            raise S2LConfigError(f"--{opt.replace('_', '-')} does not apply to --update: the model's own is used")
    try:
        ex = load_trials(a.bags, sensing=sensing, window_s=window.window_s, delay_s=window.delay_s,
                         label_file=a.labels, masses_g=a.mass, select_labels=_labels_arg(a.select_labels),
                         camera_rate=a.camera_rate, skip_bad=a.skip_bad_trials, progress=prog.messages)
    finally:
        prog.close()
    scheme = parent.scheme
    if scheme is None:
        raise S2LConfigError("the model has no target scheme; update it in code with Readout.update(trials, targets)")
    resolved = scheme.resolve_all(ex.labels)
    prog.stage(f"{len(ex.trials)} new trials from {len(ex.bags)} bag(s); {len(ex.skipped)} skipped; parent "
               f"{parent_path} ({len(parent.train_trial_ids)} trials, update {gen})")
    before = parent.predict_labels(ex.trials)
    ro = parent.update(ex.trials, scheme.targets_for(ex.labels), trial_ids=[t.trial_id for t in ex.trials],
                       forgetting=a.forget)
    after = ro.predict_labels(ex.trials)
    pre = sum(p == t for p, t in zip(before.labels, resolved))
    prog.stage(f"the parent decoded {pre}/{len(resolved)} of the new trials (prequential); updated readout: "
               f"{sum(p == t for p, t in zip(after.labels, resolved))}/{len(resolved)} (in-sample)")
    with _staged(model_path, report_path) as (model_tmp, report_tmp):
        ro.save(model_tmp)
        report = jsonable({
            "tool": "s2l-train --update",
            "library_version": __version__,
            "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "command": ["s2l-train", *(argv if argv is not None else sys.argv[1:])],
            "parent": {"path": str(parent_path), "sha256": sha256_file(parent_path),
                       "model_sha256": parent.metadata.get("model_sha256"), "n_trials": len(parent.train_trial_ids)},
            "bags": [vars(b) for b in ex.bags],
            "trials": {"n": len(ex.trials), "skipped": ex.skipped, "records": ex.records},
            "forgetting": a.forget,
            "prequential": {"correct": int(pre), "total": len(resolved), "labels": list(before.labels),
                            "truth": list(resolved)},
            "lineage": ro.lineage,
            "model": {"path": str(model_path), "sha256": sha256_file(model_tmp),
                      "n_training_trials": len(ro.train_trial_ids), "n_features": ro.n_features,
                      "train_data_sha256": ro.train_data_sha256, "calibrated": ro.is_calibrated},
            "timing_s": {"total": time.perf_counter() - t_start},
        })
        report_tmp.write_text(json.dumps(report, indent=1))
    prog.stage(f"model ({len(ro.train_trial_ids)} trials) -> {model_path}; report -> {report_path}")
    return report


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        if a.update:
            rep = update(a, argv)
            print(f"update {len(rep['lineage'])} of {rep['parent']['path']}: the parent decoded "
                  f"{rep['prequential']['correct']}/{rep['prequential']['total']} new trials; model "
                  f"{rep['model']['path']} ({rep['model']['n_training_trials']} trials)")
            return 0
        rep = train(a, argv)
    except S2LError as exc:
        print(f"s2l-train: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    v = rep["validation"]
    print(f"{v['protocol']} ({v['representation']}): {v['counts']} correct; model {rep['model']['path']}; "
          f"report {Path(a.report) if a.report else Path(rep['model']['path']).with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

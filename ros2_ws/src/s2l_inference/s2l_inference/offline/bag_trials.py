"""Bags (recorded by the live graph or written by ``s2l-sim generate``) -> readout trials.

ROS-free. The rules (docs/offline.md, "Bag -> trial rules"):

* A trial is the set of ``/s2l/trial/events`` sharing one ``trial_id`` (within one bag).
  ``ABORTED`` trials and trials without ``SHAKE_END`` are skipped with a note.
* The window is cut by the same code as live (``s2l_inference.windows``, via ``trial_windows``): it
  starts at the first sample at or after ``SHAKE_END stamp + delay`` (1 us tolerance; a gauge
  sample is stamped ``header.stamp + k / fs``, a marker frame ``header.stamp``), has
  ``round_half_up(window_s * fs)`` samples and is checked for gaps, dropped NaN or malformed
  blocks, invisible markers and saturation, with the live engine's status texts.
* The trial's recorded ringdown ends at its ``WINDOW_END`` (else at the next trial's
  ``SHAKE_START``, else at the end of the stream): a window needing samples beyond it is a
  :class:`~s2l_inference.core.WindowError` (the trial is shorter than the window).
* Label, container and payload mass come from the events, or from an override file keyed by
  trial id (CSV or YAML, ``label_files.read_label_file``), which wins.
* Trial ids that occur in more than one of the given bags (e.g. two simulated datasets, whose
  ids restart at ``-0000``) are qualified as ``<bag folder name>:<trial_id>``.

The modules: ``bag_reading`` (one bag: events and streams), ``bag_streams`` (streams into the
cutter's rings), ``trial_windows`` (one trial's window), ``label_files`` (override files),
``errors``; this one applies the rules across bags.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from s2l_common.labels import label_key

from ..core.errors import S2LConfigError, S2LDataError
from ..core.features import describe_channel_mismatch
from ..core.trials import WindowSpec
from ..windows import SATURATION_V
from .bag_reading import BagContent, BagInfo, EventTrial, count_messages, read_bag
from .errors import ChannelMismatchError, LabelFileError, UnlabelledTrialError
from .label_files import read_label_file
from .trial_windows import cut_trial

SENSINGS = ("bending", "camera", "both")

ProgressFn = Callable[[int, int], None]   # (messages done, messages total)


@dataclass
class Extraction:
    """What :func:`load_trials` found: the trials, one record per trial, skipped trials, bags."""

    trials: list[Any]                 # Trial, or (camera Trial, bending Trial) for "both"
    records: list[dict[str, Any]]
    skipped: list[dict[str, str]]
    bags: list[BagInfo]
    sensing: str
    window: WindowSpec | None
    delay_s: float

    @property
    def labels(self) -> list[Any]:
        return [r["label"] for r in self.records]

    @property
    def trial_ids(self) -> list[str]:
        return [r["trial_id"] for r in self.records]

    def containers(self) -> list[str]:
        return sorted({r["container"] for r in self.records})

    def streams(self) -> dict[str, dict[str, Any]]:
        """Channel layout per sensing stream (from the first trial)."""
        if not self.trials:
            return {}
        first = self.trials[0]
        parts = first if isinstance(first, tuple) else (first,)
        return {t.sensing: {"channels": list(t.channels), "sample_rate": t.sample_rate} for t in parts}


@dataclass
class _Labels:
    """A trial's label, container and mass after the override file, and where the label came from."""

    label: Any
    container: str
    mass: float | None
    source: str                     # "file" or "events"


class _Overrides:
    """The label override file's entries, resolved per trial, remembering which were used."""

    def __init__(self, entries: Mapping[str, Mapping[str, Any]], shared_ids: set[str]):
        self.entries = dict(entries)
        self.shared_ids = shared_ids
        self.used: set[str] = set()

    def resolve(self, et: EventTrial, tid: str) -> _Labels:
        key = tid if tid in self.entries else (et.trial_id if et.trial_id in self.entries else None)
        if key == et.trial_id and et.trial_id in self.shared_ids:
            raise LabelFileError(
                f"label file key {et.trial_id!r} is ambiguous: that trial id is in several bags; "
                f"key it as '<bag folder>:{et.trial_id}', e.g. '{tid}'")
        entry = self.entries.get(key, {}) if key is not None else {}
        if key is not None:
            self.used.add(key)
        return _Labels(entry.get("label", et.label), entry.get("container", et.container),
                       entry.get("payload_mass_g", et.payload_mass_g),
                       "file" if "label" in entry else "events")

    def unused(self) -> list[str]:
        return sorted(set(self.entries) - self.used)


def _shared_ids(contents: Sequence[BagContent]) -> set[str]:
    """Trial ids present in more than one bag (they get qualified by the bag folder's name)."""
    seen: dict[str, int] = {}
    for c in contents:
        for t in c.trials:
            seen[t.trial_id] = seen.get(t.trial_id, 0) + 1
    shared = {t for t, n in seen.items() if n > 1}
    names = [c.info.name for c in contents]
    if shared and len(set(names)) != len(names):
        raise S2LConfigError(f"bags {names} share trial ids {sorted(shared)[:3]}... and folder "
                             "names, so their trials cannot be told apart; rename a bag folder")
    return shared


def _skip_reason(et: EventTrial) -> str | None:
    """Why a trial's events give no usable trial, or None."""
    if "ABORTED" in et.events:
        return f"ABORTED ({et.detail or 'no reason given'})"
    if "SHAKE_END" not in et.events:
        return "no SHAKE_END event (recording ended during the trial?)"
    return None


def _selected(lab: _Labels, masses_g: Sequence[float] | None,
              select_labels: Sequence[Any] | None) -> bool:
    if masses_g is not None and (lab.mass is None or not np.isclose(masses_g, lab.mass, atol=1e-3).any()):
        return False
    if select_labels is not None and (lab.label is None or
                                      label_key(lab.label) not in {label_key(s) for s in select_labels}):
        return False
    return True


def _recording_end(trials: Sequence[EventTrial], k: int) -> int | None:
    """Where trial k's recorded ringdown ends: its WINDOW_END, else the next trial's SHAKE_START."""
    limit = trials[k].events.get("WINDOW_END")
    if limit is None and k + 1 < len(trials):
        limit = trials[k + 1].events.get("SHAKE_START")
    return limit


def load_trials(bag_paths: Sequence[str | Path], sensing: str = "bending",
                window_s: float | None = 3.0, delay_s: float = 0.0,
                label_file: None | str | Path | Mapping[str, Mapping[str, Any]] = None,
                masses_g: Sequence[float] | None = None,
                select_labels: Sequence[Any] | None = None,
                camera_rate: float | None = None, skip_bad: bool = False,
                progress: ProgressFn | None = None,
                saturation_v: float = SATURATION_V, allow_unlabelled: bool = False) -> Extraction:
    """Cut the trials of ``bag_paths`` into readout :class:`Trial` s (rules in the module doc).

    Args:
        bag_paths: rosbag2 folders.
        sensing: "bending" (/s2l/bending/raw), "camera" (/s2l/camera/markers) or "both" (a
            (camera, bending) tuple per trial, fused by the readout core).
        window_s: window length [s]; ``None`` returns each trial's whole recorded ringdown from
            ``SHAKE_END + delay`` to its end (for window sweeps with core.window_trials).
        delay_s: window start after SHAKE_END [s].
        label_file: CSV/YAML path (see ``label_files.read_label_file``) or an already-read mapping.
        masses_g: keep only trials with one of these payload masses [g].
        select_labels: keep only trials with one of these labels (compared as ``label_key``,
            "+2" == 2).
        camera_rate: the camera rate [Hz]; None measures it from the frame stamps.
        skip_bad: leave out trials whose window fails a check (gap, too short a recording, NaN,
            malformed input, saturation, invisible markers; each noted in ``skipped``) instead
            of failing.
        progress: called with (messages read, messages in all) while reading.
        saturation_v: gauge magnitude that counts as saturated (the inference node's default).
        allow_unlabelled: keep trials without a label (label None) instead of refusing them
            (for looking at a session, e.g. ``s2l-bag export`` of a Regrasp recording; training
            needs labels).

    Returns:
        The trials and their records, the skipped trials and the bags.

    Raises:
        S2LError: a bad option, an unreadable bag, a window that fails a check (without
            ``skip_bad``), unlabelled trials, label file entries that match nothing, or no
            usable trial at all (the errors of ``offline.errors`` and the core's).
    """
    if sensing not in SENSINGS:
        raise S2LConfigError(f"sensing must be one of {SENSINGS}, got {sensing!r}")
    sensings = ["camera", "bending"] if sensing == "both" else [sensing]
    if not bag_paths:
        raise S2LConfigError("give at least one bag folder")
    window = None if window_s is None else WindowSpec(float(window_s), float(delay_s))
    if not math.isfinite(float(delay_s)) or float(delay_s) < 0:
        raise S2LConfigError(f"delay must be >= 0 s after SHAKE_END, got {delay_s!r}")
    paths = [Path(p) for p in bag_paths]
    if len({p.resolve() for p in paths}) != len(paths):
        raise S2LConfigError("the same bag is given twice; every trial would be counted twice")
    entries = (read_label_file(label_file) if isinstance(label_file, (str, Path))   # before any bag
               else dict(label_file or {}))
    contents = _read_bags(paths, sensings, camera_rate, progress)
    _check_same_channels(contents, sensings)
    overrides = _Overrides(entries, _shared_ids(contents))

    trials: list[Any] = []
    records: list[dict[str, Any]] = []
    skipped: list[dict[str, str]] = []
    unlabelled: list[str] = []
    for c in contents:
        bag = c.info
        for k, et in enumerate(c.trials):
            tid = f"{bag.name}:{et.trial_id}" if et.trial_id in overrides.shared_ids else et.trial_id
            reason = _skip_reason(et)
            if reason:
                skipped.append({"trial_id": tid, "bag": bag.path, "reason": reason})
                continue
            lab = overrides.resolve(et, tid)
            if not _selected(lab, masses_g, select_labels):
                continue
            if lab.label is None or lab.label == "":
                if not allow_unlabelled:
                    unlabelled.append(tid)
                    continue
                lab.label = None
            t_end = et.events["SHAKE_END"]
            t0 = t_end + int(round(float(delay_s) * 1e9))
            meta = {"bag": bag.path, "bag_trial_id": et.trial_id, "label_source": lab.source,
                    "shake_end_ns": t_end, "window_start_ns": t0}
            try:
                parts = tuple(cut_trial(c.streams[s], tid, bag.path, t0, _recording_end(c.trials, k),
                                        window, lab.label, lab.container, lab.mass, meta, saturation_v)
                              for s in sensings)
            except S2LDataError as exc:   # WindowError, TrialGapError, BadWindowError
                if not skip_bad:
                    raise
                skipped.append({"trial_id": tid, "bag": bag.path, "reason": str(exc)})
                continue
            trials.append(parts if len(parts) > 1 else parts[0])
            records.append({"trial_id": tid, "bag": bag.path, "label": lab.label,
                            "container": lab.container, "payload_mass_g": lab.mass,
                            "label_source": lab.source,
                            "window_start_s": float((t0 - c.streams[sensings[-1]].first_ns) / 1e9),
                            "n_frames": [int(p.n_frames) for p in parts]})
            bag.n_trials += 1
    _check_outcome(trials, skipped, unlabelled, overrides.unused(), paths,
                   selecting=masses_g is not None or select_labels is not None)
    return Extraction(trials, records, skipped, [c.info for c in contents], sensing, window,
                      float(delay_s))


def _read_bags(paths: Sequence[Path], sensings: Sequence[str], camera_rate: float | None,
               progress: ProgressFn | None) -> list[BagContent]:
    if progress is None:
        return [read_bag(p, sensings, camera_rate) for p in paths]
    total = count_messages(paths, sensings)
    done = [0]

    def tick(n: int) -> None:
        done[0] += n
        progress(done[0], total)

    return [read_bag(p, sensings, camera_rate, tick) for p in paths]


def _check_outcome(trials: Sequence[Any], skipped: Sequence[dict[str, str]], unlabelled: Sequence[str],
                   unused: Sequence[str], paths: Sequence[Path], selecting: bool) -> None:
    """The errors that concern the whole extraction, after every trial was looked at."""
    if unlabelled:
        raise UnlabelledTrialError(
            f"{len(unlabelled)} trial(s) have no label, e.g. {list(unlabelled[:5])}: their events "
            "carry an empty label and the label file has none for them; give labels with --labels "
            "FILE (CSV trial_id,label or YAML trial_id: label)")
    if unused and not selecting:
        raise LabelFileError(f"label file names {len(unused)} trial(s) that are not in the bags "
                             f"(or were skipped), e.g. {list(unused[:5])}; fix the trial ids or remove them")
    if not trials:
        what = [f"{s['trial_id']}: {s['reason']}" for s in skipped[:3]]
        raise S2LDataError(f"no usable trials in {[str(p) for p in paths]}"
                           + (" after the mass/label selection" if selecting else "")
                           + (f"; skipped: {what}" if what else "")
                           + "; check the bags' /s2l/trial/events")


def _check_same_channels(contents: Sequence[BagContent], sensings: Sequence[str]) -> None:
    ref = contents[0]
    for c in contents[1:]:
        for s in sensings:
            a, b = ref.streams[s], c.streams[s]
            m = describe_channel_mismatch(a.channels, b.channels)
            if m:
                m = m.replace("; feed exactly the channels the model was trained on", "")
                raise ChannelMismatchError(
                    f"the {s} channels of bag {c.info.path} differ from those of bag "
                    f"{ref.info.path}: {m}; train on bags with the same channel set (one readout per "
                    "sensor layout), or select the common bags")
            if not np.isclose(a.sample_rate, b.sample_rate, rtol=1e-9, atol=0):
                raise ChannelMismatchError(
                    f"the {s} stream of bag {c.info.path} is at {b.sample_rate:g} Hz, bag "
                    f"{ref.info.path} at {a.sample_rate:g} Hz; train on bags with the same rate")


__all__ = ["load_trials", "Extraction", "SENSINGS"]

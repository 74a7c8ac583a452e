"""Bags (recorded by the live graph or written by ``s2l-sim generate``) -> readout trials.

ROS-free: bags are read with rosbags' ``AnyReader`` and the s2l typestore of
``s2l_drivers.bags``. The rules (docs/offline.md, "Bag -> trial rules"):

* A trial is the set of ``/s2l/trial/events`` sharing one ``trial_id`` (within one bag).
  ``ABORTED`` trials and trials without ``SHAKE_END`` are skipped with a note.
* Window start ``t0 = SHAKE_END stamp + delay``. The window is the ``round_half_up(window_s*fs)``
  consecutive samples of a stream starting at the first sample stamped at or after ``t0``
  (1 us clock tolerance). A gauge sample's stamp is its block's ``header.stamp + k / fs``; a
  marker frame's stamp is its ``header.stamp``.
* The trial's recorded ringdown ends at its ``WINDOW_END`` (else at the next trial's
  ``SHAKE_START``, else at the end of the stream): a window needing samples beyond it is a
  :class:`~s2l_inference.core.WindowError` (the trial is shorter than the window).
* Inside a window the sample counter (``first_sample_index`` / ``frame_index``) must be
  continuous; a jump is a :class:`TrialGapError` naming the trial.
* Label, container and payload mass come from the events, or from an override file keyed by
  trial id (CSV or YAML, :func:`read_label_file`), which wins.
* Trial ids that occur in more than one of the given bags (e.g. two simulated datasets, whose
  ids restart at ``-0000``) are qualified as ``<bag folder name>:<trial_id>``.

Everything is vectorised per stream (one concatenation, ``searchsorted`` per trial); the only
Python loop runs over messages, never over samples.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import yaml
from s2l_common.bags.digest import bag_digest

from ..core.errors import LabelError, S2LConfigError, S2LDataError, WindowError
from ..core.features import describe_channel_mismatch
from ..core.trials import Trial, WindowSpec
from ..windows import marker_channel_names

EVENTS_TOPIC = "/s2l/trial/events"
SENSING_TOPICS = {"bending": "/s2l/bending/raw", "camera": "/s2l/camera/markers"}
SENSINGS = ("bending", "camera", "both")
# Stamps on the same clock can disagree by rounding (ns integer arithmetic, float stamps of a
# driver); a sample this close before t0 still counts as "at t0".
STAMP_TOLERANCE_NS = 1_000
EVENT_KINDS = {0: "SHAKE_START", 1: "SHAKE_END", 2: "WINDOW_END", 3: "ABORTED"}


class BagContentError(S2LDataError):
    """A bag cannot be used: unreadable, or without the topics the chosen sensing needs."""


class UnlabelledTrialError(LabelError):
    """Trials without a label (neither in their events nor in the label file)."""


class ChannelMismatchError(S2LDataError):
    """The channel set (names, order, rate) of a sensing stream differs between bags."""


class TrialGapError(S2LDataError):
    """Samples are missing inside a trial's observation window."""


class LabelFileError(S2LConfigError):
    """The label override file is malformed or names trials that are not in the bags."""


ProgressFn = Callable[[int, int], None]   # (messages done, messages total)


# ---------------------------------------------------------------------------------- labels

_INT_LABEL = re.compile(r"^[+-]?\d+$")


def _label_value(v: Any) -> Any:
    """Labels as the core's schemes resolve them: "+3" stays, "3"/"-3" become ints (bar)."""
    if isinstance(v, str):
        s = v.strip()
        return int(s) if _INT_LABEL.match(s) and not s.startswith("+") else s
    return v


def read_label_file(path: Union[str, Path]) -> Dict[str, Dict[str, Any]]:
    """Read a label override file: ``{trial_id: {"label": ..., ["container"], ["payload_mass_g"]}}``.

    CSV (``.csv``): a header row with ``trial_id`` and ``label`` and optionally ``container``
    and ``payload_mass_g``. YAML/JSON (``.yaml``, ``.yml``, ``.json``): either a mapping
    ``trial_id: label`` / ``trial_id: {label: ..., container: ..., payload_mass_g: ...}``, or
    a list of such mappings with a ``trial_id`` key (optionally under a top-level ``trials:``).
    Keys may be bare trial ids or ``<bag folder name>:<trial_id>``.
    """
    p = Path(path)
    if not p.is_file():
        raise LabelFileError(f"label file {p} does not exist; give the path of a CSV or YAML file")
    allowed = {"label", "container", "payload_mass_g"}
    out: Dict[str, Dict[str, Any]] = {}

    def add(tid: Any, row: Mapping[str, Any], where: str) -> None:
        tid = str(tid).strip()
        if not tid:
            raise LabelFileError(f"{p}{where}: empty trial_id")
        if tid in out:
            raise LabelFileError(f"{p}{where}: trial_id {tid!r} appears twice; keep one entry per trial")
        unknown = sorted(set(row) - allowed)
        if unknown:
            raise LabelFileError(f"{p}{where}: unknown field(s) {unknown}; allowed: trial_id, "
                                 f"{', '.join(sorted(allowed))}")
        entry: Dict[str, Any] = {}
        if row.get("label") not in (None, ""):
            entry["label"] = _label_value(row["label"])
        if row.get("container") not in (None, ""):
            entry["container"] = str(row["container"]).strip()
        if row.get("payload_mass_g") not in (None, ""):
            try:
                entry["payload_mass_g"] = float(row["payload_mass_g"])
            except (TypeError, ValueError):
                raise LabelFileError(f"{p}{where}: payload_mass_g {row['payload_mass_g']!r} is not "
                                     "a number (grams)") from None
        if not entry:
            raise LabelFileError(f"{p}{where}: trial {tid!r} has neither label, container nor mass")
        out[tid] = entry

    if p.suffix.lower() == ".csv":
        with p.open(newline="") as f:
            reader = csv.DictReader(f)
            cols = [c.strip() for c in (reader.fieldnames or [])]
            if "trial_id" not in cols or "label" not in cols:
                raise LabelFileError(f"{p}: a label CSV needs a header row with columns trial_id,label "
                                     f"(optional: container,payload_mass_g); got {cols}")
            for n, row in enumerate(reader, start=2):
                row = {k.strip(): (v.strip() if isinstance(v, str) else v) for k, v in row.items() if k}
                add(row.pop("trial_id"), row, f" line {n}")
        return out
    if p.suffix.lower() not in (".yaml", ".yml", ".json"):
        raise LabelFileError(f"{p}: unknown label file type {p.suffix!r}; use .csv, .yaml, .yml or .json")
    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise LabelFileError(f"{p}: not valid YAML/JSON ({exc})") from None
    if isinstance(doc, dict) and set(doc) == {"trials"}:
        doc = doc["trials"]
    if isinstance(doc, dict):
        for tid, v in doc.items():
            add(tid, v if isinstance(v, dict) else {"label": v}, f" entry {tid!r}")
    elif isinstance(doc, list):
        for n, v in enumerate(doc):
            if not isinstance(v, dict) or "trial_id" not in v:
                raise LabelFileError(f"{p} item {n}: expected a mapping with trial_id and label")
            v = dict(v)
            add(v.pop("trial_id"), v, f" item {n}")
    else:
        raise LabelFileError(f"{p}: expected a mapping trial_id -> label or a list of "
                             "{trial_id, label} entries")
    return out


# ---------------------------------------------------------------------------------- streams


@dataclass
class Stream:
    """One sensing stream of one bag, concatenated: samples, their stamps and counters."""

    sensing: str
    topic: str
    channels: Tuple[str, ...]
    sample_rate: float
    data: np.ndarray        # (S, C) float32 (camera: NaN for invisible markers)
    stamps_ns: np.ndarray   # (S,) int64, non-decreasing
    counter: np.ndarray     # (S,) int64: global sample index / frame index
    unit: str = ""

    def first_at(self, t0_ns: int) -> int:
        """Index of the first sample stamped at or after ``t0_ns`` (within the tolerance)."""
        return int(np.searchsorted(self.stamps_ns, t0_ns - STAMP_TOLERANCE_NS, side="left"))

    def count_until(self, i0: int, limit_ns: Optional[int]) -> int:
        if limit_ns is None:
            return self.data.shape[0] - i0
        return int(np.searchsorted(self.stamps_ns, limit_ns - STAMP_TOLERANCE_NS, side="left")) - i0


@dataclass
class _BlockCollector:
    sensing: str
    topic: str
    channels: Optional[Tuple[str, ...]] = None
    rate: Optional[float] = None
    unit: str = ""
    firsts: List[int] = field(default_factory=list)
    stamps: List[int] = field(default_factory=list)
    arrays: List[np.ndarray] = field(default_factory=list)

    def add_block(self, msg, bag: Path) -> None:
        from s2l_common.blocks import unpack

        names = tuple(msg.channel_names)
        if self.channels is None:
            self.channels, self.rate, self.unit = names, float(msg.sample_rate_hz), msg.unit
        elif names != self.channels or float(msg.sample_rate_hz) != self.rate:
            raise ChannelMismatchError(
                f"bag {bag}: {self.topic} changes its channels or rate mid-stream (block at sample "
                f"{msg.first_sample_index}); split the recording where the acquisition was reconfigured")
        try:
            arr = unpack(msg)
        except ValueError as exc:
            raise BagContentError(f"bag {bag}: malformed SensorBlock at sample "
                                  f"{msg.first_sample_index}: {exc}") from None
        self.firsts.append(int(msg.first_sample_index))
        self.stamps.append(_stamp(msg.header))
        self.arrays.append(arr)

    def add_frame(self, msg, bag: Path) -> None:
        ids = tuple(msg.marker_ids)
        if self.channels is None:
            self.channels = tuple(marker_channel_names(ids))   # the live node's names
            self._ids = ids
        elif ids != self._ids:
            raise ChannelMismatchError(f"bag {bag}: marker ids change mid-stream at frame "
                                       f"{msg.frame_index}; re-assign ids once per recording")
        xy = np.asarray(msg.xy, dtype=np.float32)
        vis = np.asarray(msg.visible, dtype=bool)
        if xy.size != 2 * len(ids) or vis.size != len(ids):
            raise BagContentError(f"bag {bag}: MarkerFrame {msg.frame_index} has {xy.size} "
                                  f"coordinates / {vis.size} flags for {len(ids)} markers")
        # an invisible marker has no position, whatever the tracker wrote there
        xy = np.where(np.repeat(vis, 2), xy, np.float32("nan"))
        self.firsts.append(int(msg.frame_index))
        self.stamps.append(_stamp(msg.header))
        self.arrays.append(xy[None, :])

    def finish(self, bag: Path, camera_rate: Optional[float]) -> Stream:
        if not self.arrays:
            raise BagContentError(f"bag {bag}: topic {self.topic} has no messages; record the "
                                  f"{self.sensing} stream or choose another --sensing")
        firsts = np.asarray(self.firsts, dtype=np.int64)
        stamps = np.asarray(self.stamps, dtype=np.int64)
        counts = np.fromiter((a.shape[0] for a in self.arrays), dtype=np.int64, count=len(self.arrays))
        order = np.argsort(firsts, kind="stable")
        if not np.array_equal(order, np.arange(order.size)):   # blocks logged out of order
            firsts, stamps, counts = firsts[order], stamps[order], counts[order]
            arrays = [self.arrays[i] for i in order]
        else:
            arrays = self.arrays
        data = np.concatenate(arrays, axis=0)
        block_start = np.cumsum(counts) - counts                  # position of each block's row 0
        local = np.arange(data.shape[0], dtype=np.int64) - np.repeat(block_start, counts)
        counter = np.repeat(firsts, counts) + local
        if self.sensing == "bending":
            rate = float(self.rate)
            stamps_s = np.repeat(stamps, counts) + np.round(local * (1e9 / rate)).astype(np.int64)
        else:
            rate = camera_rate if camera_rate is not None else _frame_rate(stamps, firsts, bag)
            stamps_s = stamps
        if (np.diff(stamps_s) < 0).any():
            k = int(np.flatnonzero(np.diff(stamps_s) < 0)[0])
            raise BagContentError(f"bag {bag}: {self.topic} stamps go backwards at sample counter "
                                  f"{counter[k + 1]}; the stream's clock is inconsistent")
        return Stream(self.sensing, self.topic, tuple(self.channels), rate, data, stamps_s, counter,
                      self.unit)


def _stamp(hdr) -> int:
    t = hdr.stamp
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def _frame_rate(stamps: np.ndarray, frames: np.ndarray, bag: Path) -> float:
    """Camera rate from the frame stamps (MarkerFrame carries none): least-squares slope of stamp
    over frame index, rounded to 0.01 Hz (the sim's 30 Hz grid alternates 33/34 ms steps, so a
    median step would say 30.3 Hz)."""
    if stamps.size < 3 or frames[-1] == frames[0]:
        raise BagContentError(f"bag {bag}: too few marker frames to determine the camera rate; "
                              "pass --camera-rate")
    slope = np.polyfit((frames - frames[0]).astype(np.float64), (stamps - stamps[0]).astype(np.float64), 1)[0]
    if not slope > 0:
        raise BagContentError(f"bag {bag}: marker frame stamps do not increase; pass --camera-rate")
    return round(1e9 / slope, 2)


# ---------------------------------------------------------------------------------- bags


@dataclass
class BagInfo:
    path: str
    name: str
    sha256: str
    size_bytes: int
    topics: Dict[str, int]
    n_trials: int = 0


@dataclass
class _EventTrial:
    trial_id: str
    order: int
    events: Dict[str, int] = field(default_factory=dict)
    container: str = ""
    payload_mass_g: Optional[float] = None
    label: Any = None
    detail: str = ""


@dataclass
class _BagContent:
    info: BagInfo
    trials: List[_EventTrial]
    streams: Dict[str, Stream]


def _read_bag(path: Path, sensings: Sequence[str], camera_rate: Optional[float],
              progress: Optional[Callable[[int], None]]) -> _BagContent:
    from s2l_common.bags.reading import BagReadError, open_bag

    if not path.exists():
        raise BagContentError(f"bag {path} does not exist; give a rosbag2 folder (metadata.yaml + .mcap)")
    opened = open_bag(path)
    try:
        reader = opened.__enter__()
    except BagReadError as exc:
        raise BagContentError(str(exc)) from None
    try:
        topics = {}
        for c in reader.connections:
            topics[c.topic] = topics.get(c.topic, 0) + c.msgcount
        needed = [EVENTS_TOPIC] + [SENSING_TOPICS[s] for s in sensings]
        missing = [t for t in needed if topics.get(t, 0) == 0]
        if missing:
            hint = ("record the sequencer's trial events (or write them when generating)"
                    if EVENTS_TOPIC in missing else
                    "choose a --sensing whose topic the bag has")
            raise BagContentError(
                f"bag {path} has no messages on {', '.join(missing)} (it has: "
                f"{', '.join(f'{t} ({n})' for t, n in sorted(topics.items())) or 'nothing'}); {hint}")
        conns = [c for c in reader.connections if c.topic in needed]
        collectors = {s: _BlockCollector(s, SENSING_TOPICS[s]) for s in sensings}
        by_topic = {SENSING_TOPICS[s]: collectors[s] for s in sensings}
        trials: Dict[str, _EventTrial] = {}
        done = 0
        for conn, _t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == EVENTS_TOPIC:
                _add_event(trials, msg)
            elif conn.topic == SENSING_TOPICS["bending"]:
                by_topic[conn.topic].add_block(msg, path)
            else:
                by_topic[conn.topic].add_frame(msg, path)
            done += 1
            if progress is not None and done % 2000 == 0:
                progress(2000)
        if progress is not None:
            progress(done % 2000)
    finally:
        opened.__exit__(None, None, None)
    streams = {s: c.finish(path, camera_rate) for s, c in collectors.items()}
    sha, size = bag_digest(path)
    info = BagInfo(str(path), path.name, sha, size, topics)
    return _BagContent(info, sorted(trials.values(), key=lambda t: t.order), streams)


def _add_event(trials: Dict[str, _EventTrial], msg) -> None:
    tid = msg.trial_id
    tr = trials.get(tid)
    if tr is None:
        tr = trials[tid] = _EventTrial(tid, len(trials))
    kind = EVENT_KINDS.get(int(msg.kind), f"kind{int(msg.kind)}")
    tr.events.setdefault(kind, _stamp(msg.header))
    if msg.container:
        tr.container = msg.container
    m = float(msg.payload_mass_g)
    if math.isfinite(m):
        tr.payload_mass_g = m
    if msg.label:
        tr.label = _label_value(msg.label)
    if msg.detail:
        tr.detail = msg.detail


def _count_messages(paths: Sequence[Path], sensings: Sequence[str]) -> int:
    from s2l_common.bags.reading import BagReadError, bag_summary

    want = {EVENTS_TOPIC, *(SENSING_TOPICS[s] for s in sensings)}
    total = 0
    for p in paths:
        try:
            total += sum(t.count for n, t in bag_summary(p).topics.items() if n in want)
        except BagReadError:  # reported with its reason by _read_bag
            pass
    return total


# ---------------------------------------------------------------------------------- trials


@dataclass
class Extraction:
    """What :func:`load_trials` found: the trials, one record per trial, skipped trials, bags."""

    trials: List[Any]                 # Trial, or (camera Trial, bending Trial) for "both"
    records: List[Dict[str, Any]]
    skipped: List[Dict[str, str]]
    bags: List[BagInfo]
    sensing: str
    window: Optional[WindowSpec]
    delay_s: float
    notes: List[str] = field(default_factory=list)

    @property
    def labels(self) -> List[Any]:
        return [r["label"] for r in self.records]

    @property
    def trial_ids(self) -> List[str]:
        return [r["trial_id"] for r in self.records]

    def containers(self) -> List[str]:
        return sorted({r["container"] for r in self.records})

    def streams(self) -> Dict[str, Dict[str, Any]]:
        """Channel layout per sensing stream (from the first trial)."""
        if not self.trials:
            return {}
        first = self.trials[0]
        parts = first if isinstance(first, tuple) else (first,)
        return {t.sensing: {"channels": list(t.channels), "sample_rate": t.sample_rate} for t in parts}


def load_trials(bag_paths: Sequence[Union[str, Path]], sensing: str = "bending",
                window_s: Optional[float] = 3.0, delay_s: float = 0.0,
                label_file: Union[None, str, Path, Mapping[str, Mapping[str, Any]]] = None,
                masses_g: Optional[Sequence[float]] = None,
                select_labels: Optional[Sequence[Any]] = None,
                camera_rate: Optional[float] = None, skip_bad: bool = False,
                progress: Optional[ProgressFn] = None) -> Extraction:
    """Cut the trials of ``bag_paths`` into readout :class:`Trial` s (rules in the module doc).

    sensing       "bending" (/s2l/bending/raw), "camera" (/s2l/camera/markers) or "both"
                  (a (camera, bending) tuple per trial, fused by the readout core)
    window_s      window length [s]; ``None`` returns each trial's whole recorded ringdown from
                  ``SHAKE_END + delay`` to its end (for window sweeps with core.window_trials)
    label_file    CSV/YAML path (see :func:`read_label_file`) or an already-read mapping
    masses_g      keep only trials with one of these payload masses [g]
    select_labels keep only trials with one of these labels (compared as strings, "+2" == 2)
    skip_bad      leave out trials with a gap, a too-short recording or NaN samples in their
                  window (each noted in ``skipped``) instead of failing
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
    overrides = (read_label_file(label_file) if isinstance(label_file, (str, Path))
                 else dict(label_file or {}))
    total = _count_messages(paths, sensings) if progress is not None else 0
    done = [0]

    def tick(n: int) -> None:
        done[0] += n
        progress(done[0], total)

    contents = [_read_bag(p, sensings, camera_rate, tick if progress is not None else None) for p in paths]
    _check_same_channels(contents, sensings)

    # trial ids shared by several bags get qualified with the bag's folder name
    seen: Dict[str, int] = {}
    for c in contents:
        for t in c.trials:
            seen[t.trial_id] = seen.get(t.trial_id, 0) + 1
    names = [c.info.name for c in contents]
    dup_ids = {t for t, n in seen.items() if n > 1}
    if dup_ids and len(set(names)) != len(names):
        raise S2LConfigError(f"bags {names} share trial ids {sorted(dup_ids)[:3]}... and folder "
                             "names, so their trials cannot be told apart; rename a bag folder")

    used_keys: set = set()
    records: List[Dict[str, Any]] = []
    trials: List[Any] = []
    skipped: List[Dict[str, str]] = []
    unlabelled: List[str] = []
    notes: List[str] = []
    for c in contents:
        bag = c.info
        for k, et in enumerate(c.trials):
            tid = f"{bag.name}:{et.trial_id}" if et.trial_id in dup_ids else et.trial_id
            if "ABORTED" in et.events:
                skipped.append({"trial_id": tid, "bag": bag.path,
                                "reason": f"ABORTED ({et.detail or 'no reason given'})"})
                continue
            if "SHAKE_END" not in et.events:
                skipped.append({"trial_id": tid, "bag": bag.path,
                                "reason": "no SHAKE_END event (recording ended during the trial?)"})
                continue
            ov_key = tid if tid in overrides else (et.trial_id if et.trial_id in overrides else None)
            if ov_key == et.trial_id and et.trial_id in dup_ids:
                raise LabelFileError(
                    f"label file key {et.trial_id!r} is ambiguous: that trial id is in several bags; "
                    f"key it as '<bag folder>:{et.trial_id}', e.g. '{tid}'")
            ov = overrides.get(ov_key, {}) if ov_key is not None else {}
            if ov_key is not None:
                used_keys.add(ov_key)
            label = ov.get("label", et.label)
            container = ov.get("container", et.container)
            mass = ov.get("payload_mass_g", et.payload_mass_g)
            if masses_g is not None and (mass is None or not np.isclose(masses_g, mass, atol=1e-3).any()):
                continue
            if select_labels is not None and (label is None or
                                              _label_key(label) not in {_label_key(l) for l in select_labels}):
                continue
            if label is None or label == "":
                unlabelled.append(tid)
                continue
            t_end = et.events["SHAKE_END"]
            t0 = t_end + int(round(float(delay_s) * 1e9))
            limit = et.events.get("WINDOW_END")
            if limit is None:
                nxt = c.trials[k + 1].events.get("SHAKE_START") if k + 1 < len(c.trials) else None
                limit = nxt
            meta = {"bag": bag.path, "bag_trial_id": et.trial_id,
                    "label_source": "file" if "label" in ov else "events",
                    "shake_end_ns": t_end, "window_start_ns": t0}
            try:
                parts = tuple(_cut(c.streams[s], tid, bag.path, t0, limit, window, label, container,
                                   mass, meta) for s in sensings)
            except S2LDataError as exc:   # WindowError, TrialGapError, NaN samples
                if not skip_bad:
                    raise
                skipped.append({"trial_id": tid, "bag": bag.path, "reason": str(exc)})
                continue
            trials.append(parts if len(parts) > 1 else parts[0])
            records.append({"trial_id": tid, "bag": bag.path, "label": label, "container": container,
                            "payload_mass_g": mass, "label_source": meta["label_source"],
                            "window_start_s": float((t0 - c.streams[sensings[-1]].stamps_ns[0]) / 1e9),
                            "n_frames": [int(p.n_frames) for p in parts]})
            bag.n_trials += 1
    if unlabelled:
        raise UnlabelledTrialError(
            f"{len(unlabelled)} trial(s) have no label, e.g. {unlabelled[:5]}: their events carry "
            "an empty label and the label file has none for them; give labels with --labels FILE "
            "(CSV trial_id,label or YAML trial_id: label)")
    unused = sorted(set(overrides) - used_keys)
    if unused and masses_g is None and select_labels is None:
        raise LabelFileError(f"label file names {len(unused)} trial(s) that are not in the bags "
                             f"(or were skipped), e.g. {unused[:5]}; fix the trial ids or remove them")
    if not trials:
        what = [f"{s['trial_id']}: {s['reason']}" for s in skipped[:3]]
        raise S2LDataError(f"no usable trials in {[str(p) for p in paths]}"
                           + (f" after the mass/label selection" if masses_g or select_labels else "")
                           + (f"; skipped: {what}" if what else "")
                           + "; check the bags' /s2l/trial/events")
    return Extraction(trials, records, skipped, [c.info for c in contents], sensing, window,
                      float(delay_s), notes)


def _label_key(label: Any) -> str:
    if isinstance(label, (int, np.integer)) and not isinstance(label, bool):
        return f"{int(label):+d}" if int(label) != 0 else "0"
    s = str(label).strip()
    return _label_key(int(s)) if _INT_LABEL.match(s) else s


def _cut(st: Stream, tid: str, bag: str, t0: int, limit: Optional[int], window: Optional[WindowSpec],
         label: Any, container: str, mass: Optional[float], meta: Dict[str, Any]) -> Trial:
    """The window (or the whole ringdown) of one stream of one trial, as a core Trial."""
    i0 = st.first_at(t0)
    available = max(st.count_until(i0, limit), 0)
    n = available if window is None else window.n_frames(st.sample_rate)
    # Gaps first: lost samples also shorten the recording, and "samples lost" is the true cause.
    # A counter jump between samples j and j+1 lost the samples stamped between them; it matters
    # when that interval overlaps the window [t0, t0 + n / fs).
    win_end = t0 + int(round(n * 1e9 / st.sample_rate))
    lo, hi = max(i0 - 1, 0), min(i0 + min(n, available) + 1, st.counter.size)
    jumps = np.flatnonzero(np.diff(st.counter[lo:hi]) != 1) + lo
    jumps = [j for j in jumps if st.stamps_ns[j] < win_end and st.stamps_ns[j + 1] > t0 + STAMP_TOLERANCE_NS]
    if jumps:
        j = int(jumps[0])
        c0, c1 = int(st.counter[j]), int(st.counter[j + 1])
        into = max(st.stamps_ns[j] + 1e9 / st.sample_rate - t0, 0) / 1e9   # first lost sample
        raise TrialGapError(
            f"trial {tid} in bag {bag}: {st.sensing} samples are missing inside the window "
            f"({c1 - c0 - 1} lost between counter {c0} and {c1}, {into:.3f} s into it; "
            f"{len(jumps)} gap(s)); re-record the trial, or pass --skip-bad-trials to leave such "
            "trials out")
    if window is not None and n > available:
        have = available / st.sample_rate
        end = "its WINDOW_END" if limit is not None else "the end of the recording"
        raise WindowError(
            f"trial {tid} in bag {bag}: the {window.window_s:g} s {st.sensing} window needs "
            f"{n} samples at {st.sample_rate:g} Hz from SHAKE_END + {window.delay_s:g} s, but "
            f"only {available} ({have:.3f} s) were recorded before {end}; use --window <= "
            f"{have:.3f} (or a smaller --delay), or record a longer ringdown")
    if n < 1:
        raise WindowError(f"trial {tid} in bag {bag}: no {st.sensing} samples after SHAKE_END "
                          "+ delay; record the ringdown")
    counter = st.counter[i0:i0 + n]
    data = st.data[i0:i0 + n]
    try:
        return Trial(data, st.sample_rate, st.channels, trial_id=tid, sensing=st.sensing,
                     container=container or "", payload_mass_g=mass, label=label, shake_end_s=0.0,
                     window=window, meta=dict(meta, first_counter=int(counter[0]) if n else None))
    except S2LDataError as exc:
        raise S2LDataError(f"bag {bag}: {exc} (pass --skip-bad-trials to leave such trials out)") from None


def _check_same_channels(contents: Sequence[_BagContent], sensings: Sequence[str]) -> None:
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


__all__ = [
    "load_trials", "read_label_file", "Extraction", "BagInfo", "Stream",
    "BagContentError", "UnlabelledTrialError", "ChannelMismatchError", "TrialGapError",
    "LabelFileError", "SENSINGS", "SENSING_TOPICS", "EVENTS_TOPIC", "STAMP_TOLERANCE_NS",
]

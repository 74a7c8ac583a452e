"""A bag's trials in plot-friendly formats (``s2l-bag export``), ROS-free.

The trials are cut by the offline extraction (``s2l_inference.offline.load_trials``, the rules of
docs/offline.md): by default each trial's whole recorded ringdown, from the first sample at or
after SHAKE_END (+ delay) to its WINDOW_END, or ``window_s`` of it. Two outputs, each optional:

* a Parquet table (pyarrow), one row per sample: ``trial_id``, ``label`` (null when the trial has
  none), ``container``, ``payload_mass_g``, ``bag``, ``sample`` (0.. within the trial),
  ``stamp_ns`` (acquisition time), ``t_since_shake_end_s``, then one float32 column per channel
  (the recorded values, unchanged); one row group per trial; the file's key-value metadata
  ``s2l`` holds the sensing, rate, channels, window and source bags as JSON.
  ``pandas.read_parquet(path)`` opens it as a DataFrame.
* a bag (rosbag2, MCAP, the project's bag layer) with one ``std_msgs/msg/Float64`` topic per
  channel, ``/s2l/bending/ch/<channel>`` (camera: ``/s2l/camera/ch/<marker>_x`` / ``_y``), one
  message per sample logged at its acquisition time, plus the source's ``/s2l/trial/events`` and
  ``/s2l/com/estimate`` unchanged: in Foxglove or PlotJuggler every channel is a named series
  (``/s2l/bending/ch/gauge_m1_a.data``). The live view (``s2l_viz``) serves the same topics.

Nothing is ever overwritten: an output that exists is refused before anything is read.
"""
from __future__ import annotations

import heapq
import itertools
import json
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from s2l_common.bags import BagWriter, serialize
from s2l_common.bags.reading import raw_messages
from s2l_common.labels import label_key

#: Per-channel plot topics of each sensing stream: <prefix>/<channel name>.
CHANNEL_PREFIX = {"bending": "/s2l/bending/ch", "camera": "/s2l/camera/ch"}
FLOAT64 = "std_msgs/msg/Float64"
#: Source topics copied into the exported bag unchanged (they mark the trials in a plot).
COPIED_TOPICS = {"/s2l/trial/events": "s2l_msgs/msg/TrialEvent", "/s2l/com/estimate": "s2l_msgs/msg/ComEstimate"}
_NAME_TOKEN = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
#: CDR encapsulation header (little endian, plain CDR) of every message rclpy and rosbags write.
_CDR_LE = np.frombuffer(b"\x00\x01\x00\x00", np.uint8)

ProgressFn = Callable[[str, int, int], None]    # (stage, done, total)


class ExportError(ValueError):
    """The export cannot be done as asked; the message names what to change."""


def channel_topic(sensing: str, channel: str) -> str:
    """The plot topic of one channel, e.g. ``/s2l/bending/ch/gauge_m1_a``.

    Raises:
        ExportError: the channel name is not a valid ROS name token.
    """
    if not _NAME_TOKEN.match(channel):
        raise ExportError(f"channel name {channel!r} cannot be a ROS topic name token (letters, digits, "
                          "'_', starting with a letter); rename the channel at its driver")
    return f"{CHANNEL_PREFIX[sensing]}/{channel}"


def float64_cdr(values: np.ndarray) -> list[bytes]:
    """The CDR bytes of one ``std_msgs/msg/Float64`` per value (vectorised; the layout is the
    4-byte encapsulation header then the little-endian double, as ``serialize`` writes it).

    Args:
        values: 1-D array of numbers.

    Returns:
        One bytes object per value.
    """
    v = np.ascontiguousarray(values, dtype="<f8")
    buf = np.empty((v.size, 12), np.uint8)
    buf[:, :4] = _CDR_LE
    buf[:, 4:] = v.view(np.uint8).reshape(-1, 8)
    out = [row.tobytes() for row in buf]
    if out and out[0] != serialize(_float64_msg(float(v[0])), FLOAT64):   # the layout, checked once
        raise RuntimeError("std_msgs/Float64 CDR layout differs from the typestore's serialisation")
    return out


def _float64_msg(x: float):
    from s2l_common.bags import make_msg

    return make_msg(FLOAT64, data=x)


@dataclass
class ExportResult:
    """What an export wrote."""

    n_trials: int
    n_samples: int
    channels: list
    parquet: Path | None = None
    bag: Path | None = None
    skipped: list = field(default_factory=list)
    bag_counts: dict = field(default_factory=dict)


def _check_outputs(parquet: Path | None, bag: Path | None) -> None:
    if parquet is None and bag is None:
        raise ExportError("nothing to write: give a Parquet file and/or a bag folder")
    for what, p in (("Parquet file", parquet), ("bag folder", bag)):
        if p is not None and p.exists():
            raise ExportError(f"the {what} {p} already exists; choose a new path (nothing is ever "
                              "overwritten) or remove it first")
    if parquet is not None and not parquet.parent.is_dir():
        raise ExportError(f"folder {parquet.parent} does not exist; create it first")


def _times(trial) -> np.ndarray:
    """Acquisition time [ns] of each sample of a cut trial (no gaps inside: the cutter checks)."""
    k = np.arange(trial.n_frames, dtype=np.int64)
    return trial.meta["first_sample_ns"] + np.round(k * (1e9 / trial.sample_rate)).astype(np.int64)


def _label_text(label) -> str | None:
    return None if label is None else label_key(label)


def trial_table(trial, record: dict):
    """One trial as a pyarrow Table (the Parquet rows; columns in the module doc)."""
    import pyarrow as pa

    n = trial.n_frames
    stamps = _times(trial)
    t_rel = (stamps - trial.meta["shake_end_ns"]) / 1e9
    mass = record["payload_mass_g"]
    cols = {
        "trial_id": pa.array([record["trial_id"]] * n, pa.string()),
        "label": pa.array([_label_text(record["label"])] * n, pa.string()),
        "container": pa.array([record["container"] or ""] * n, pa.string()),
        "payload_mass_g": pa.array([np.nan if mass is None else float(mass)] * n, pa.float64()),
        "bag": pa.array([Path(record["bag"]).name] * n, pa.string()),
        "sample": pa.array(np.arange(n, dtype=np.int64)),
        "stamp_ns": pa.array(stamps),
        "t_since_shake_end_s": pa.array(t_rel),
    }
    for c, name in enumerate(trial.channels):
        cols[name] = pa.array(trial.data[:, c].astype(np.float32))
    return pa.table(cols)


def _write_parquet(path: Path, ex, meta: dict, progress: ProgressFn | None) -> int:
    import pyarrow.parquet as pq

    tmp = path.with_name(path.name + ".part")
    rows = 0
    writer = None
    try:
        for k, (trial, rec) in enumerate(zip(ex.trials, ex.records)):
            table = trial_table(trial, rec)
            if writer is None:
                schema = table.schema.with_metadata({"s2l": json.dumps(meta)})
                writer = pq.ParquetWriter(tmp, schema)
            writer.write_table(table.replace_schema_metadata(schema.metadata))
            rows += table.num_rows
            if progress is not None:
                progress("parquet", k + 1, len(ex.trials))
        writer.close()
        writer = None
        os.replace(tmp, path)   # a complete file or none
    finally:
        if writer is not None:
            writer.close()
        if tmp.exists():
            tmp.unlink()
    return rows


def _sample_messages(trial, topics: list[str]) -> Iterator[tuple[int, int, str, bytes]]:
    """(log time, order, topic, CDR) of every sample of every channel of a trial, in time order."""
    stamps = _times(trial)
    per_channel = [float64_cdr(trial.data[:, c]) for c in range(trial.n_channels)]
    for k, t in enumerate(stamps.tolist()):
        for c, topic in enumerate(topics):
            yield t, 1, topic, per_channel[c][k]


def _write_bag(path: Path, ex, sensing: str, progress: ProgressFn | None) -> dict:
    channels = list(ex.trials[0].channels)
    topics = [channel_topic(sensing, c) for c in channels]
    copied = []
    for bag in dict.fromkeys(rec["bag"] for rec in ex.records):
        copied += [(t, 0, topic, raw) for topic, t, raw in raw_messages(bag, list(COPIED_TOPICS))]
    copied.sort(key=lambda m: m[0])
    kinds = {t: "stream" for t in topics}
    with BagWriter(path, topics={**{t: FLOAT64 for t in topics}, **COPIED_TOPICS}, qos=kinds) as w:
        # trials never overlap: one after the other is in time order (and one trial in memory)
        trials = sorted(ex.trials, key=lambda tr: tr.meta["first_sample_ns"])
        samples = itertools.chain.from_iterable(_sample_messages(tr, topics) for tr in trials)
        for done, (t, _, topic, raw) in enumerate(heapq.merge(copied, samples, key=lambda m: (m[0], m[1]))):
            w.write_raw(topic, raw, t)
            if progress is not None and done % 20000 == 0:
                progress("bag", done, -1)
        counts = w.counts
    return counts


def export_trials(bags: Sequence[str | os.PathLike], parquet: str | os.PathLike | None = None,
                  bag: str | os.PathLike | None = None, sensing: str = "bending",
                  window_s: float | None = None, delay_s: float = 0.0,
                  label_file: str | os.PathLike | None = None, skip_bad: bool = False,
                  progress: ProgressFn | None = None) -> ExportResult:
    """Export the trials of ``bags`` to a Parquet table and/or a per-channel bag.

    Args:
        bags: rosbag2 folders (recorded or generated).
        parquet: the Parquet file to write (must not exist); None: none.
        bag: the bag folder to write (must not exist); None: none.
        sensing: "bending" or "camera".
        window_s: only this much of each trial from SHAKE_END + delay [s]; None: the whole
            recorded ringdown (to the trial's WINDOW_END).
        delay_s: start after SHAKE_END [s].
        label_file: label override file (as ``s2l-train --labels``).
        skip_bad: leave out trials the cutter refuses (gaps, NaN, ...) instead of failing.
        progress: called with (stage, done, total) while reading and writing ("read", "parquet",
            "bag"; total -1 when unknown).

    Returns:
        What was written.

    Raises:
        ExportError: an output exists, nothing to write, a bad option.
        S2LError: the trials cannot be cut (the offline extraction's errors, with their fixes).
    """
    from s2l_inference.offline.bag_trials import load_trials

    if sensing not in CHANNEL_PREFIX:
        raise ExportError(f"sensing must be one of {sorted(CHANNEL_PREFIX)}, got {sensing!r}")
    parquet_path = None if parquet is None else Path(parquet)
    bag_path = None if bag is None else Path(bag)
    _check_outputs(parquet_path, bag_path)
    ex = load_trials(list(bags), sensing=sensing, window_s=window_s, delay_s=delay_s,
                     label_file=label_file, skip_bad=skip_bad, allow_unlabelled=True,
                     progress=None if progress is None else (lambda d, t: progress("read", d, t)))
    channels = list(ex.trials[0].channels)
    for c in channels:
        channel_topic(sensing, c)   # refuse unusable names before writing anything
    meta = {"sensing": sensing, "sample_rate_hz": ex.trials[0].sample_rate, "channels": channels,
            "window_s": window_s, "delay_s": delay_s, "bags": [b.path for b in ex.bags],
            "skipped": ex.skipped}
    result = ExportResult(len(ex.trials), sum(t.n_frames for t in ex.trials), channels,
                          skipped=list(ex.skipped))
    if parquet_path is not None:
        _write_parquet(parquet_path, ex, meta, progress)
        result.parquet = parquet_path
    if bag_path is not None:
        result.bag_counts = _write_bag(bag_path, ex, sensing, progress)
        result.bag = bag_path
    return result


__all__ = ["CHANNEL_PREFIX", "COPIED_TOPICS", "ExportError", "ExportResult", "channel_topic",
           "float64_cdr", "trial_table", "export_trials"]

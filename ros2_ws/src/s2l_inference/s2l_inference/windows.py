"""The one window cutter: sensor messages -> samples by index -> the checked ringdown window.

The live inference engine (``s2l_inference.engine``) and the offline trial extraction
(``s2l_inference.offline``) both cut their windows here, so a window cut live and the same window
cut from a bag are identical by construction (tests/offline/test_live_matches_offline.py):

* :func:`ingest_block` / :func:`ingest_frame` check one SensorBlock / MarkerFrame and store its
  samples in a ``SampleRing`` (``sample_ring.py``) keyed by sample index
  (``first_sample_index`` / ``frame_index``). Sample k of a block was taken at ``stamp + k / rate``; a jump in the index
  is a gap (the missing samples stay missing, never interpolated). A block with non-finite
  values is stored as *dropped* with the reason; a block whose header cannot be trusted
  (inconsistent sizes, bad rate) is only noted: its samples are a gap that names it;
* the window after SHAKE_END starts at the first sample at or after ``SHAKE_END.stamp + delay``
  (``SampleRing.index_at_or_after``, 1 us stamp tolerance) and has
  ``round_half_up(window_s * rate)`` samples (:func:`window_samples`);
* :func:`cut_window` copies it out and checks it, in this order: before the oldest held sample
  (saying whether its samples were overwritten, e.g. by a block longer than the ring) or past
  the newest one (only ever the samples the ring holds for these indices are decoded); gaps;
  dropped blocks (NaN, malformed); channels and rate against a readout's stream layout (when
  given); then invisible markers (camera) or saturation (gauges). Each finding is a
  :class:`Problem` whose text is what the node publishes as the ComEstimate status.

Inputs are the ROS messages themselves or anything with the same fields (rclpy and rosbags
messages alike): ``header.stamp.sec/nanosec``, ``channel_names``, ``sample_rate_hz``,
``first_sample_index``, ``num_samples``, ``data`` (SensorBlock); ``frame_index``,
``marker_ids``, ``xy``, ``visible`` (MarkerFrame). No rclpy, no wall clock.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from s2l_common.blocks import unpack
from s2l_common.contract import stamp_to_ns

from .core.features import describe_channel_mismatch
from .core.trials import round_half_up
from .sample_ring import MISSING, PRESENT, SampleRing

BENDING = "bending"
CAMERA = "camera"
SENSINGS = (BENDING, CAMERA)

#: A gauge sample whose magnitude reaches this marks the window saturated: the NI 9205's top
#: code at +-10 V reads 9.9997 V.
SATURATION_V = 9.99

#: The sample rates a SensorBlock may declare [Hz]: beyond any strain-gauge DAQ either way. A
#: ring of ``buffer_s`` is allocated at the rate, and sample times are ``index / rate``.
MIN_SAMPLE_RATE_HZ, MAX_SAMPLE_RATE_HZ = 1e-3, 1e6


def rate_problem(rate: float) -> str | None:
    """Why a SensorBlock's ``sample_rate_hz`` cannot be used, or None."""
    if not (math.isfinite(rate) and MIN_SAMPLE_RATE_HZ <= rate <= MAX_SAMPLE_RATE_HZ):
        return (f"sample_rate_hz is {rate!r} (a rate is {MIN_SAMPLE_RATE_HZ:g} to "
                f"{MAX_SAMPLE_RATE_HZ:g} Hz)")
    return None


def marker_channel_names(marker_ids: Sequence[str]) -> list[str]:
    """Channel names of a MarkerFrame's interleaved ``xy``: ``m00_x, m00_y, m01_x, ...``.

    A camera readout must be trained with these names (the column order of ``xy``), exactly as a
    bending readout is trained with the SensorBlock's ``channel_names``.
    """
    return [f"{m}_{axis}" for m in marker_ids for axis in ("x", "y")]


def window_samples(window_s: float, rate: float) -> int:
    """Samples in a window of ``window_s`` seconds at ``rate`` Hz (``round_half_up``)."""
    return round_half_up(window_s * rate)


# ----------------------------------------------------------------------------------------------
# Messages into rings.


@dataclass(frozen=True)
class Ingested:
    """What one message did to its ring."""

    dropped: str = ""              # why the message was dropped ("" when its samples are stored)
    note: str | None = None     # the ring was cleared first (layout change, index went back)
    advanced: bool = True          # the stream moved on (samples stored or marked dropped)


def ingest_block(ring: SampleRing, msg: Any) -> Ingested:
    """Check one SensorBlock and store its samples (or the reason they are unusable).

    Args:
        ring: the bending stream's ring.
        msg: a SensorBlock (or anything with its fields).

    Returns:
        What happened. A block with non-finite values but a header consistent with the stream
        is stored as dropped (its indices known to be bad); a block whose header cannot be
        trusted (rate, sizes) is only noted and leaves a gap (``advanced`` False).
    """
    first, n = int(msg.first_sample_index), int(msg.num_samples)
    rate = float(msg.sample_rate_hz)
    reason = rate_problem(rate)
    if not reason:
        try:
            samples = unpack(msg)
        except ValueError as exc:
            reason = str(exc)
        else:
            bad = ~np.isfinite(samples)
            if not bad.any():
                note = ring.prepare(first, msg.channel_names, rate)
                ring.add(first, stamp_to_ns(msg.header.stamp), samples, n)
                return Ingested(note=note)
            reason = f"{int(bad.sum())} non-finite values (NaN/inf)"
            if ring.channels and tuple(msg.channel_names) == ring.channels and rate == ring.rate:
                # Consistent header, unusable values: its samples are known to be bad.
                note = ring.prepare(first, ring.channels, ring.rate)
                ring.add(first, stamp_to_ns(msg.header.stamp), None, n,
                         f"block at index {first} ({n} samples) dropped: {reason}", "nan")
                return Ingested(reason, note)
    # The header itself may be wrong (num_samples, rate): do not let it move the stream. Its
    # samples stay missing (a gap) and the window names the block.
    ring.note_dropped(first, f"block at index {first} ({n} samples) dropped: {reason}",
                      "nan" if "non-finite" in reason else "malformed")
    return Ingested(reason, advanced=False)


def ingest_frame(ring: SampleRing, msg: Any, rate: float) -> Ingested:
    """Check one MarkerFrame and store it as one camera sample (invisible markers as NaN).

    Args:
        ring: the camera stream's ring.
        msg: a MarkerFrame (or anything with its fields).
        rate: the camera's frame rate [Hz] (MarkerFrame carries none).

    Returns:
        What happened; an inconsistent frame is noted and leaves a gap (``advanced`` False).
    """
    index = int(msg.frame_index)
    ids = tuple(msg.marker_ids)
    xy = np.asarray(msg.xy, dtype=np.float32)
    vis = np.asarray(msg.visible, dtype=bool)
    reason = ""
    if not ids or xy.size != 2 * len(ids) or vis.size != len(ids):
        reason = f"{xy.size} coordinates and {vis.size} visibility flags for {len(ids)} marker ids"
    else:
        xy = xy.reshape(len(ids), 2).copy()
        if not np.isfinite(xy[vis]).all():
            reason = "non-finite coordinates of a visible marker"
        xy[~vis] = np.nan  # never a guessed position
    if reason:
        ring.note_dropped(index, f"frame {index} dropped: {reason}",
                          "nan" if "non-finite" in reason else "malformed")
        return Ingested(reason, advanced=False)
    note = ring.prepare(index, marker_channel_names(ids), rate)
    ring.add(index, stamp_to_ns(msg.header.stamp), xy.reshape(1, -1), 1)
    return Ingested(note=note)


# ----------------------------------------------------------------------------------------------
# Windows.


@dataclass(frozen=True)
class Problem:
    """One reason a window cannot be decoded."""

    kind: str        # "before_buffer", "incomplete", "gap", "nan", "malformed", "layout",
                     # "markers", "saturated"
    text: str        # the ComEstimate status text
    offset: int | None = None   # first affected sample, counted from the window start


@dataclass(frozen=True, eq=False)
class Window:
    """The samples of one stream's window and its check."""

    sensing: str
    start: int                      # sample index of its first sample
    n: int
    data: np.ndarray | None      # (n, C) float32; None when the ring no longer holds them
    state: np.ndarray | None     # (n,) MISSING / PRESENT / DROPPED per sample
    channels: tuple[str, ...]
    rate: float
    last_ns: int                    # acquisition time of its last sample
    problems: tuple[Problem, ...]

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def status(self) -> str:
        """"ok", or the problems' texts joined by "; " (what the node publishes)."""
        return "; ".join(p.text for p in self.problems) or "ok"


def layout_problem(layout: Any, ring: SampleRing) -> str | None:
    """Why a stream does not fit a readout's stream layout, or None.

    Args:
        layout: the readout's ``StreamLayout`` of this stream (``channels``, ``n_channels``,
            ``sample_rate``).
        ring: the stream.

    Returns:
        None also while the stream has not been seen (nothing to compare yet).
    """
    sensing = ring.sensing
    if ring.empty and not ring.channels:
        return None
    names = list(ring.channels)
    if layout.channels is not None:
        m = describe_channel_mismatch(layout.channels, names)
        if m:
            return (f"channels do not match readout ({sensing}): model has {len(layout.channels)} "
                    f"channels, stream has {len(names)}: {m}")
    elif layout.n_channels != len(names):
        return (f"channels do not match readout ({sensing}): model has {layout.n_channels} "
                f"channels, stream has {len(names)}")
    if sensing == BENDING and not math.isclose(layout.sample_rate, ring.rate, rel_tol=1e-9):
        return (f"sample rate does not match readout ({sensing}): trained at "
                f"{layout.sample_rate:g} Hz, stream is at {ring.rate:g} Hz")
    return None


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(offset, length) of the runs of True in a 1-D bool array."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate([[0], mask.view(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), (ends - starts).tolist()))


def cut_window(ring: SampleRing, start: int, n: int, *, saturation_v: float = SATURATION_V,
               layout: Any = None, buffer_note: str = "") -> Window:
    """Copy out and check the ``n`` samples of ``ring`` from index ``start``.

    Args:
        ring: the stream (all of the window's indices should have been reached; a window
            that is not is refused as "incomplete" rather than cut from older samples).
        start: the window's first sample index (``SampleRing.index_at_or_after``).
        n: its length (:func:`window_samples`).
        saturation_v: gauge magnitude that counts as saturated.
        layout: a readout's ``StreamLayout`` to check channels and rate against; None: no check.
        buffer_note: appended to the "before the oldest sample" text (e.g. the buffer length).

    Returns:
        The window; its ``problems`` are empty when it may be decoded. ``data`` is None when the
        ring does not hold all of its samples.
    """
    last_ns = ring.time_of(start + n - 1)
    base = dict(sensing=ring.sensing, start=start, n=n, channels=ring.channels, rate=ring.rate,
                last_ns=last_ns)
    # Ring positions outside oldest..next_index-1 hold other samples (older or newer ones at
    # the same position modulo the capacity): never copy them out as this window's.
    if start < ring.oldest:
        note = f"; {buffer_note}" if buffer_note else ""
        text = (f"window starts before the oldest buffered {ring.sensing} sample (needs index "
                f"{start}, oldest buffered {ring.oldest}{note})")
        if ring.first_index is not None and start >= ring.first_index:
            # Received, then pushed out by newer samples (a SHAKE_END older than the ring, or
            # one block longer than the ring), as opposed to a stream that began too late.
            text += ": its samples were overwritten by newer ones"
        return Window(data=None, state=None, problems=(Problem("before_buffer", text),), **base)
    if ring.next_index is None or start + n > ring.next_index:
        newest = ring.next_index - 1 if ring.next_index is not None else None
        return Window(data=None, state=None, problems=(Problem(
            "incomplete", f"window not complete: needs {ring.sensing} samples up to index "
            f"{start + n - 1}, newest is {newest}"),), **base)
    data, state = ring.window(start, n)
    problems: list[Problem] = []
    unit = "samples" if ring.sensing == BENDING else "frames"
    tag = "gap" if ring.sensing == BENDING else "camera gap"
    for off, length in _runs(state == MISSING):
        problems.append(Problem("gap", f"{tag}: {length} {unit} lost at index {start + off}", off))
    for first, _, reason, kind in ring.dropped_in(start, start + n):
        prefix = "nan in window: " if kind == "nan" else "malformed input: "
        problems.append(Problem(kind, prefix + f"{ring.sensing} {reason}", max(first - start, 0)))
    mismatch = layout_problem(layout, ring) if layout is not None else None
    if mismatch:
        problems.append(Problem("layout", mismatch))
    else:
        present = data[state == PRESENT]
        if ring.sensing == CAMERA:
            hidden = np.isnan(present[:, 0::2]).sum(axis=0)
            ids = [c[:-2] for c in ring.channels[0::2]]  # "m07_x" -> "m07"
            lost = [f"{m} ({k}/{n} frames)" for m, k in zip(ids, hidden.tolist()) if k]
            if lost:
                problems.append(Problem("markers", "markers not visible in window: " + ", ".join(lost)))
        else:
            sat = (np.abs(present) >= saturation_v).any(axis=0)
            if sat.any():
                problems.append(Problem("saturated", "saturated: " + ", ".join(
                    c for c, s in zip(ring.channels, sat) if s)))
    return Window(data=data, state=state, problems=tuple(problems), **base)


__all__ = [
    "BENDING", "CAMERA", "SENSINGS", "SATURATION_V", "MIN_SAMPLE_RATE_HZ", "MAX_SAMPLE_RATE_HZ", "rate_problem",
    "marker_channel_names", "window_samples",
    "Ingested", "ingest_block", "ingest_frame", "Problem", "Window", "layout_problem", "cut_window",
]

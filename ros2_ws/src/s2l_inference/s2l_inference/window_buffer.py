"""ROS-free core of inference_node: sample ring buffers, ringdown windows, checks, readout call.

The node (``inference_node.py``) only converts messages; everything that decides *when* a
window is complete and *whether* it may be decoded lives here, so it is unit-testable without
DDS and behaves identically live, in replay and under sim time:

* one :class:`SampleRing` per sensing stream ("bending" = SensorBlocks, "camera" =
  MarkerFrames), keyed by sample index (``first_sample_index`` / ``frame_index``). Sample k of a
  block was taken at ``stamp + k / rate``; a jump in the index is a gap (the missing samples are
  remembered as missing, never interpolated);
* at SHAKE_END a window opens: it starts at the first sample at or after
  ``SHAKE_END.stamp + delay_s`` and has ``round_half_up(window_s * rate)`` samples per stream;
  it is complete when the sample index of its last sample has been reached (a later sample also
  counts, so a lost last sample does not stall it). No wall-clock time is involved anywhere;
* a complete window is checked (before the oldest buffered sample, gaps, dropped malformed or
  non-finite blocks, channel names and sample rate against the readout, invisible markers,
  saturation) and then decoded with the readout that was active when the window *opened*
  (``Readout.predict_one`` + the model's target scheme, restricted to the candidates).

Inputs are the ROS messages themselves or any object with the same fields (duck typing): the
engine reads ``header.stamp.sec/nanosec``, ``channel_names``, ``sample_rate_hz``,
``first_sample_index``, ``num_samples``, ``data`` (SensorBlock); ``frame_index``,
``marker_ids``, ``xy``, ``visible`` (MarkerFrame); ``trial_id``, ``kind``, ``detail``
(TrialEvent). Nothing here imports rclpy.
"""
from __future__ import annotations

import bisect
import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from s2l_common.blocks import unpack

from .core import Readout, S2LConfigError, S2LError, TargetScheme, Trial
from .core.features import describe_channel_mismatch
from .core.trials import round_half_up

BENDING = "bending"
CAMERA = "camera"
SENSINGS = (BENDING, CAMERA)

# TrialEvent.kind values (s2l_msgs/msg/TrialEvent.msg); repeated so that this module needs no
# generated message code.
SHAKE_START, SHAKE_END, WINDOW_END, ABORTED = 0, 1, 2, 3

# A sample within this much of the window start counts as "at" it (absorbs float stamps).
STAMP_TOLERANCE_NS = 1000

# Open windows kept at most; beyond, the oldest is answered as never completed.
MAX_OPEN_WINDOWS = 64

# Dropped-block reasons kept per ring (older ones are forgotten first).
MAX_DROPPED_NOTES = 1000

# Per-sample state in a ring.
MISSING, PRESENT, DROPPED = 0, 1, 2

NO_READOUT = "no readout loaded: call /s2l/inference/load_readout or set readout:=..."


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time (or anything with sec/nanosec) -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def marker_channel_names(marker_ids: Sequence[str]) -> List[str]:
    """Channel names of a MarkerFrame's interleaved ``xy``: ``m00_x, m00_y, m01_x, ...``.

    A camera readout must be trained with these names (the column order of ``xy``), exactly as a
    bending readout is trained with the SensorBlock's ``channel_names``.
    """
    return [f"{m}_{axis}" for m in marker_ids for axis in ("x", "y")]


class SampleRing:
    """The last ``capacity_s`` seconds of one stream, addressed by absolute sample index.

    Storage is allocated on the first sample (channel count and rate come from the stream). A
    change of channel names or sample rate, or a sample index that goes backwards (the source
    restarted, or a bag is replayed again), clears the ring: its old samples cannot belong to
    the same acquisition.
    """

    def __init__(self, sensing: str, capacity_s: float):
        self.sensing = sensing
        self.capacity_s = float(capacity_s)
        self.channels: Tuple[str, ...] = ()
        self.rate = 0.0
        self.capacity = 0
        self.data = np.zeros((0, 0), np.float32)
        self.state = np.zeros(0, np.uint8)
        self.next_index: Optional[int] = None  # one past the newest index received
        self.oldest = 0                         # oldest index still held
        # Block index for time <-> sample index: first index, stamp, count (sorted by index).
        self._firsts: List[int] = []
        self._stamps: List[int] = []
        self._counts: List[int] = []
        self._dropped: "OrderedDict[int, Tuple[int, str]]" = OrderedDict()  # first -> (n, reason)
        self.gaps = 0
        self.samples_lost = 0
        self.resets = 0

    # -- ingestion -------------------------------------------------------------------------

    @property
    def empty(self) -> bool:
        return self.next_index is None

    def _reset(self, channels: Tuple[str, ...], rate: float) -> None:
        self.channels, self.rate = channels, rate
        self.capacity = max(1, int(math.ceil(self.capacity_s * rate)))
        self.data = np.zeros((self.capacity, len(channels)), np.float32)
        self.state = np.zeros(self.capacity, np.uint8)
        self.next_index = None
        self.oldest = 0
        self._firsts, self._stamps, self._counts = [], [], []
        self._dropped.clear()

    def prepare(self, first: int, channels: Sequence[str], rate: float) -> Optional[str]:
        """Make the ring ready for samples starting at ``first``; returns a note if it was reset."""
        channels = tuple(channels)
        note = None
        if self.empty and not self.channels:
            self._reset(channels, rate)
        elif channels != self.channels or not math.isclose(rate, self.rate, rel_tol=1e-9):
            note = (f"{self.sensing} stream layout changed ({len(self.channels)} channels at "
                    f"{self.rate:g} Hz -> {len(channels)} at {rate:g} Hz): buffer cleared")
            self._reset(channels, rate)
            self.resets += 1
        elif self.next_index is not None and first < self.next_index:
            note = (f"{self.sensing} sample index went back from {self.next_index - 1} to {first} "
                    "(source restarted or bag replayed): buffer cleared")
            self._reset(channels, rate)
            self.resets += 1
        return note

    def add(self, first: int, stamp: int, samples: Optional[np.ndarray], n: int,
            dropped_reason: str = "") -> None:
        """Store ``n`` samples from index ``first`` (block stamp = time of sample ``first``).

        ``samples=None`` records a dropped block: its indices are marked DROPPED with the reason,
        so a window containing them says why instead of reporting a plain gap.
        """
        cap = self.capacity
        if self.next_index is None:
            self.oldest = first
        elif first > self.next_index:
            self.gaps += 1
            self.samples_lost += first - self.next_index
            lo = max(self.next_index, first - cap)
            self._fill_state(lo, first, MISSING)
        end = first + n
        if n > cap:  # only the newest `cap` samples fit
            if samples is not None:
                samples = samples[n - cap:]
            first, n = end - cap, cap
        pos = first % cap
        head = min(n, cap - pos)
        if samples is not None:
            self.data[pos:pos + head] = samples[:head]
            self.data[:n - head] = samples[head:]
            self._fill_state(first, end, PRESENT)
        else:
            self._fill_state(first, end, DROPPED)
            self._dropped[first] = (n, dropped_reason)
        self.next_index = end
        self.oldest = max(self.oldest, end - cap)
        self._firsts.append(first)
        self._stamps.append(stamp)
        self._counts.append(n)
        self._prune()

    def note_dropped(self, first: int, reason: str) -> None:
        """Remember a block dropped without storing anything (its header is not trusted)."""
        self._dropped[first] = (1, reason)
        while len(self._dropped) > MAX_DROPPED_NOTES:
            self._dropped.popitem(last=False)

    def _fill_state(self, lo: int, hi: int, value: int) -> None:
        if hi <= lo:
            return
        cap = self.capacity
        if hi - lo >= cap:
            self.state[:] = value
            return
        a, b = lo % cap, hi % cap
        if a < b:
            self.state[a:b] = value
        else:
            self.state[a:] = value
            self.state[:b] = value

    def _prune(self) -> None:
        # Drop index entries of blocks that lie entirely before the oldest held sample, in
        # batches (list deletion from the front is O(n)).
        k = 0
        while k < len(self._firsts) - 1 and self._firsts[k + 1] <= self.oldest:
            k += 1
        if k > 64:
            del self._firsts[:k], self._stamps[:k], self._counts[:k]
        while self._dropped:
            first, (n, _) = next(iter(self._dropped.items()))
            if first + n > self.oldest:
                break
            self._dropped.popitem(last=False)

    # -- queries ---------------------------------------------------------------------------

    def index_at_or_after(self, t: int) -> Optional[int]:
        """Index of the first sample taken at or after time ``t`` [ns]; None until known.

        Known once a block containing ``t`` or a block after it has arrived. When ``t`` falls
        into a gap the index lies inside the gap (the window then reports the gap), so lost
        samples never shift a window.
        """
        if self.empty:
            return None
        i = bisect.bisect_right(self._stamps, t) - 1
        per_ns = self.rate / 1e9
        if i >= 0:
            f, s, n = self._firsts[i], self._stamps[i], self._counts[i]
            j = f + math.ceil((t - s - STAMP_TOLERANCE_NS) * per_ns)
            j = max(j, f)
            if j <= f + n - 1:
                return j                                   # inside block i
            if i + 1 < len(self._firsts):
                return min(j, self._firsts[i + 1])         # in a gap before block i + 1
            # Right after the newest block: the next sample to come (or, if samples are lost
            # before it, the gap the window will report). Later than that: not known yet.
            return j if j == f + n else None
        f, s = self._firsts[0], self._stamps[0]
        return f + math.ceil((t - s - STAMP_TOLERANCE_NS) * per_ns)

    def time_of(self, index: int) -> int:
        """Acquisition time [ns] of sample ``index`` (extrapolated from its block at the rate)."""
        if self.empty:
            raise ValueError("empty ring")
        i = max(bisect.bisect_right(self._firsts, index) - 1, 0)
        return self._stamps[i] + int(round((index - self._firsts[i]) * 1e9 / self.rate))

    def reached(self, index: int) -> bool:
        return self.next_index is not None and self.next_index > index

    def window(self, start: int, n: int) -> Tuple[np.ndarray, np.ndarray]:
        """Copies of (samples (n, C) float32, per-sample state (n,)) of indices start..start+n-1."""
        cap = self.capacity
        pos = start % cap
        if pos + n <= cap:
            return self.data[pos:pos + n].copy(), self.state[pos:pos + n].copy()
        head = cap - pos
        return (np.concatenate([self.data[pos:], self.data[:n - head]]),
                np.concatenate([self.state[pos:], self.state[:n - head]]))

    def dropped_in(self, start: int, end: int) -> List[Tuple[int, int, str]]:
        """Dropped blocks overlapping indices [start, end): (first, n, reason)."""
        return [(f, n, r) for f, (n, r) in self._dropped.items() if f < end and f + n > start]


def _runs(mask: np.ndarray) -> List[Tuple[int, int]]:
    """(offset, length) of the runs of True in a 1-D bool array."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate([[0], mask.view(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), (ends - starts).tolist()))


# ----------------------------------------------------------------------------------------------
# The readout as the node uses it.


@dataclass(frozen=True, eq=False)
class ActiveReadout:
    """A loaded readout plus everything a window needs from it, fixed at load time."""

    readout: Readout
    path: str
    model_id: str
    sensings: Tuple[str, ...]       # node stream of each model stream, in model order
    window_s: float
    delay_s: float
    n_frames: Tuple[int, ...]       # window length per model stream
    candidates: TargetScheme        # the model's scheme restricted to the candidate set

    @property
    def target_labels(self) -> Tuple[str, ...]:
        return self.candidates.labels

    @property
    def sensing(self) -> str:
        return "+".join(self.sensings)

    @property
    def representation(self) -> str:
        return self.readout.representation

    @property
    def is_bar(self) -> bool:
        return self.readout.scheme is not None and self.readout.scheme.name == "bar"

    def describe(self) -> str:
        return (f"loaded {self.model_id} from {self.path}: {self.sensing} {self.representation}, "
                f"window {self.window_s:g} s after a {self.delay_s:g} s delay, "
                f"candidates {', '.join(self.target_labels)}")


def model_id_of(readout: Readout, path: str) -> str:
    """The model file's id: its ``model_id`` metadata field if present, else file name + the
    first 12 hex digits of the training-data hash (identifies what it was trained on)."""
    explicit = readout.metadata.get("model_id") if readout.metadata else None
    if explicit:
        return str(explicit)
    return f"{Path(path).stem}-{readout.train_data_sha256[:12]}"


def load_active_readout(path: str, *, window_s: float = -1.0, delay_s: float = -1.0,
                        candidates: Sequence[str] = (), buffer_s: float = 10.0,
                        camera_rate_hz: float = 30.0) -> ActiveReadout:
    """Load and check a model file for live use; raises an S2LError whose message says why not.

    ``window_s`` / ``delay_s`` < 0 take the model's training window.
    """
    if window_s == 0:
        raise S2LConfigError("window_s must be > 0 (or < 0 for the model file's window)")
    ro = Readout.load(path)
    sensings = []
    for i, s in enumerate(ro.layout):
        name = s.sensing or BENDING  # an unnamed single stream is the bending gauges
        if name not in SENSINGS:
            raise S2LConfigError(
                f"{path}: model stream {i} has sensing {s.sensing!r}; inference_node reads "
                f"{BENDING!r} (/s2l/bending/raw) and {CAMERA!r} (/s2l/camera/markers); train "
                "with Trial(sensing=...) set to one of them")
        if s.sample_rate is None:
            raise S2LConfigError(f"{path}: model stream {i} ({name}) has no sample rate; train "
                                 "it on Trial objects (which carry the rate)")
        if name == CAMERA and not math.isclose(s.sample_rate, camera_rate_hz, rel_tol=1e-9):
            raise S2LConfigError(
                f"{path}: camera readout trained at {s.sample_rate:g} Hz but camera_rate_hz is "
                f"{camera_rate_hz:g}; set camera_rate_hz to the tracker's frame rate")
        sensings.append(name)
    if len(set(sensings)) != len(sensings):
        raise S2LConfigError(f"{path}: model streams {sensings} repeat a sensing stream")
    if ro.scheme is None:
        raise S2LConfigError(f"{path}: the readout has no target scheme, so it cannot be decoded "
                             "to a label; fit it with fit_labels() or scheme=...")
    model_window = ro.window
    if model_window is None and ro.n_frames is not None:
        model_window_s, model_delay_s = ro.n_frames[0] / ro.layout[0].sample_rate, 0.0
    elif model_window is not None:
        model_window_s, model_delay_s = model_window.window_s, model_window.delay_s
    else:
        model_window_s = model_delay_s = None
    w = float(window_s) if window_s >= 0 else model_window_s
    d = float(delay_s) if delay_s >= 0 else model_delay_s
    if w is None or d is None or w <= 0:
        raise S2LConfigError(f"{path}: the model file records no observation window; set "
                             "window_s (> 0) and delay_s (>= 0)")
    n_frames = tuple(round_half_up(w * s.sample_rate) for s in ro.layout)
    if ro.n_frames is not None and n_frames != tuple(ro.n_frames):
        raise S2LConfigError(
            f"{path}: window_s={w:g} s gives {list(n_frames)} samples per stream, the readout was "
            f"trained on {list(ro.n_frames)}; use the model's window (window_s:=-1)")
    if d + w >= buffer_s:
        raise S2LConfigError(f"{path}: delay {d:g} s + window {w:g} s does not fit in buffer_s="
                             f"{buffer_s:g} s; raise buffer_s")
    # Restricted once here (LabelError names an unknown candidate), not per trial.
    sub = ro.scheme.subset(tuple(c for c in candidates if c) or None)
    return ActiveReadout(ro, str(path), model_id_of(ro, str(path)), tuple(sensings), w, d,
                         n_frames, sub)


# ----------------------------------------------------------------------------------------------
# Windows and results.


@dataclass
class WindowResult:
    """What the node publishes as a ComEstimate (``status`` "ok" or why there is no estimate)."""

    trial_id: str
    status: str
    stamp_ns: int
    model_id: str = ""
    sensing: str = ""
    representation: str = ""
    output: np.ndarray = field(default_factory=lambda: np.zeros(0))
    label: str = ""
    offset: float = math.nan
    target_labels: Tuple[str, ...] = ()
    target_distances: np.ndarray = field(default_factory=lambda: np.zeros(0))
    margin: float = math.nan
    compute_ms: float = math.nan

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass
class OpenWindow:
    trial_id: str
    readout: ActiveReadout      # the readout active when the window opened
    start_ns: int               # SHAKE_END + delay
    starts: List[Optional[int]]  # first sample index per model stream (None until known)


@dataclass
class Counters:
    blocks_received: int = 0
    blocks_dropped: int = 0
    frames_received: int = 0
    frames_dropped: int = 0
    trials_estimated: int = 0
    trials_failed: int = 0
    last_compute_ms: float = math.nan


class InferenceEngine:
    """Ring buffers + open windows + the active readout; every input returns finished results."""

    def __init__(self, *, buffer_s: float = 10.0, saturation_v: float = 9.99,
                 window_s: float = -1.0, delay_s: float = -1.0, candidates: Sequence[str] = (),
                 camera_rate_hz: float = 30.0, warn: Callable[[str], None] = lambda msg: None,
                 remember_trials: int = 1000):
        self.buffer_s = float(buffer_s)
        self.saturation_v = float(saturation_v)
        self.window_s, self.delay_s = float(window_s), float(delay_s)
        self.candidates = tuple(candidates)
        self.camera_rate_hz = float(camera_rate_hz)
        self.warn = warn
        self.rings: Dict[str, SampleRing] = {s: SampleRing(s, buffer_s) for s in SENSINGS}
        self.active: Optional[ActiveReadout] = None
        self.no_readout_status = NO_READOUT
        self.open: "OrderedDict[str, OpenWindow]" = OrderedDict()
        self._finished: "OrderedDict[str, None]" = OrderedDict()
        self._remember = int(remember_trials)
        self.counters = Counters()

    # -- readout ---------------------------------------------------------------------------

    def load(self, path: str) -> ActiveReadout:
        """Load ``path`` and make it active for windows opened from now on.

        Raises S2LError with the exact reason; the previous readout then stays active. If the
        stream's channels are already known they are checked now, so a model for another rig is
        rejected at load time rather than at the next trial.
        """
        new = load_active_readout(path, window_s=self.window_s, delay_s=self.delay_s,
                                  candidates=self.candidates, buffer_s=self.buffer_s,
                                  camera_rate_hz=self.camera_rate_hz)
        problems = [p for i in range(len(new.sensings)) if (p := self._layout_problem(new, i))]
        if problems:
            raise S2LConfigError(f"{path}: " + "; ".join(problems))
        self.active = new
        return new

    def set_load_failure(self, reason: str) -> None:
        """No readout is active because loading failed: trials report this reason."""
        self.active = None
        self.no_readout_status = f"no readout loaded: {reason}"

    def _layout_problem(self, ar: ActiveReadout, i: int) -> Optional[str]:
        sensing = ar.sensings[i]
        ring = self.rings[sensing]
        if ring.empty and not ring.channels:
            return None  # stream not seen yet: checked per window
        lay = ar.readout.layout[i]
        names = list(ring.channels)
        if lay.channels is not None:
            m = describe_channel_mismatch(lay.channels, names)
            if m:
                return (f"channels do not match readout ({sensing}): model has {len(lay.channels)} "
                        f"channels, stream has {len(names)}: {m}")
        elif lay.n_channels != len(names):
            return (f"channels do not match readout ({sensing}): model has {lay.n_channels} "
                    f"channels, stream has {len(names)}")
        if sensing == BENDING and not math.isclose(lay.sample_rate, ring.rate, rel_tol=1e-9):
            return (f"sample rate does not match readout ({sensing}): trained at "
                    f"{lay.sample_rate:g} Hz, stream is at {ring.rate:g} Hz")
        return None

    # -- stream input ----------------------------------------------------------------------

    def add_block(self, msg) -> List[WindowResult]:
        """One SensorBlock (bending). A malformed block is dropped, counted and remembered."""
        c = self.counters
        c.blocks_received += 1
        ring = self.rings[BENDING]
        first, n = int(msg.first_sample_index), int(msg.num_samples)
        rate = float(msg.sample_rate_hz)
        reason = ""
        samples = None
        if not (math.isfinite(rate) and rate > 0):
            reason = f"sample_rate_hz is {rate!r}"
        else:
            try:
                samples = unpack(msg)
            except ValueError as exc:
                reason = str(exc)
            else:
                bad = ~np.isfinite(samples)
                if bad.any():
                    reason = f"{int(bad.sum())} non-finite values (NaN/inf)"
                    samples = None
        if reason:
            c.blocks_dropped += 1
            self.warn(f"dropped SensorBlock at index {first} ({n} samples): {reason}")
            what = f"block at index {first} ({n} samples) dropped: {reason}"
            if samples is None and "non-finite" in reason and ring.channels \
                    and tuple(msg.channel_names) == ring.channels and rate == ring.rate:
                # Consistent header, unusable values: its samples are known to be bad.
                note = ring.prepare(first, ring.channels, ring.rate)
                ring.add(first, stamp_ns(msg.header.stamp), None, n, what)
            else:
                # The header itself may be wrong (num_samples, rate): do not let it move the
                # stream. Its samples stay missing (a gap) and the window names the block.
                ring.note_dropped(first, what)
                return []
        else:
            note = ring.prepare(first, msg.channel_names, rate)
            ring.add(first, stamp_ns(msg.header.stamp), samples, n)
        if note:
            self._stream_reset(BENDING, note)
        return self._poll(BENDING)

    def add_frame(self, msg) -> List[WindowResult]:
        """One MarkerFrame (camera, one sample). Invisible markers are stored as NaN."""
        c = self.counters
        c.frames_received += 1
        ring = self.rings[CAMERA]
        index = int(msg.frame_index)
        ids = tuple(msg.marker_ids)
        xy = np.asarray(msg.xy, dtype=np.float32)
        vis = np.asarray(msg.visible, dtype=bool)
        reason = ""
        if not ids or xy.size != 2 * len(ids) or vis.size != len(ids):
            reason = (f"{xy.size} coordinates and {vis.size} visibility flags for "
                      f"{len(ids)} marker ids")
        else:
            xy = xy.reshape(len(ids), 2).copy()
            if not np.isfinite(xy[vis]).all():
                reason = "non-finite coordinates of a visible marker"
            xy[~vis] = np.nan  # never a guessed position
        if reason:
            c.frames_dropped += 1
            self.warn(f"dropped MarkerFrame {index}: {reason}")
            ring.note_dropped(index, f"frame {index} dropped: {reason}")
            return []
        else:
            note = ring.prepare(index, marker_channel_names(ids), self.camera_rate_hz)
            ring.add(index, stamp_ns(msg.header.stamp), xy.reshape(1, -1), 1)
        if note:
            self._stream_reset(CAMERA, note)
        return self._poll(CAMERA)

    def _stream_reset(self, sensing: str, note: str) -> None:
        # Indices of the new acquisition are unrelated to the old ones: open windows find
        # their start again by time.
        self.warn(note)
        for w in self.open.values():
            for i, s in enumerate(w.readout.sensings):
                if s == sensing:
                    w.starts[i] = None

    # -- trial events ----------------------------------------------------------------------

    def event(self, msg) -> List[WindowResult]:
        kind, tid = int(msg.kind), str(msg.trial_id)
        if kind == SHAKE_END:
            return self.shake_end(tid, stamp_ns(msg.header.stamp))
        if kind == ABORTED:
            return self.abort(tid, str(msg.detail), stamp_ns(msg.header.stamp))
        return []  # SHAKE_START / WINDOW_END: completion is decided by sample index

    def shake_end(self, trial_id: str, t: int) -> List[WindowResult]:
        if trial_id in self.open or trial_id in self._finished:
            self.warn(f"trial {trial_id!r}: repeated SHAKE_END ignored")
            return []
        ar = self.active
        if ar is None:
            self._finish(trial_id)
            self.counters.trials_failed += 1
            return [WindowResult(trial_id, self.no_readout_status, t)]
        self.open[trial_id] = OpenWindow(trial_id, ar, t + int(round(ar.delay_s * 1e9)),
                                         [None] * len(ar.sensings))
        done = []
        while len(self.open) > MAX_OPEN_WINDOWS:
            # A stream that stopped for good, with nobody sending ABORTED: answer the oldest
            # trial instead of holding its window forever.
            old = self.open.popitem(last=False)[1]
            self._finish(old.trial_id)
            self.counters.trials_failed += 1
            streams = " / ".join(old.readout.sensings)
            done.append(WindowResult(
                old.trial_id, f"window never completed: {MAX_OPEN_WINDOWS} newer trials opened "
                f"since (is the {streams} stream publishing?)", old.start_ns, old.readout.model_id,
                old.readout.sensing, old.readout.representation))
        return done + self._poll(None)

    def abort(self, trial_id: str, detail: str, t: int) -> List[WindowResult]:
        """ABORTED cancels the trial's open window and answers with status "aborted: ..."
        (so whoever waits for the estimate is never left waiting)."""
        w = self.open.pop(trial_id, None)
        self._finish(trial_id)  # a SHAKE_END arriving after the abort is ignored
        if w is None:
            return []
        self.counters.trials_failed += 1
        ar = w.readout
        return [WindowResult(trial_id, "aborted" + (f": {detail}" if detail else ""), t,
                             ar.model_id, ar.sensing, ar.representation)]

    def _finish(self, trial_id: str) -> None:
        self._finished[trial_id] = None
        while len(self._finished) > self._remember:
            self._finished.popitem(last=False)

    # -- windows ---------------------------------------------------------------------------

    def _poll(self, sensing: Optional[str]) -> List[WindowResult]:
        done = []
        for w in list(self.open.values()):
            if sensing is not None and sensing not in w.readout.sensings:
                continue
            if self._complete(w):
                del self.open[w.trial_id]
                self._finish(w.trial_id)
                done.append(self.evaluate(w))
        return done

    def _complete(self, w: OpenWindow) -> bool:
        ar = w.readout
        complete = True
        for i, sensing in enumerate(ar.sensings):
            ring = self.rings[sensing]
            if w.starts[i] is None:
                w.starts[i] = ring.index_at_or_after(w.start_ns)
            if w.starts[i] is None or not ring.reached(w.starts[i] + ar.n_frames[i] - 1):
                complete = False
        return complete

    def evaluate(self, w: OpenWindow) -> WindowResult:
        """Check a complete window and decode it (or say why not)."""
        ar = w.readout
        problems: List[str] = []
        arrays = []
        last_ns = []
        for i, sensing in enumerate(ar.sensings):
            ring, start, n = self.rings[sensing], w.starts[i], ar.n_frames[i]
            last_ns.append(ring.time_of(start + n - 1))
            unit = "samples" if sensing == BENDING else "frames"
            if start < ring.oldest:
                problems.append(
                    f"window starts before the oldest buffered {sensing} sample (needs index "
                    f"{start}, oldest buffered {ring.oldest}; buffer_s={self.buffer_s:g})")
                continue
            data, state = ring.window(start, n)
            for off, length in _runs(state == MISSING):
                tag = "gap" if sensing == BENDING else "camera gap"
                problems.append(f"{tag}: {length} {unit} lost at index {start + off}")
            for _, _, reason in ring.dropped_in(start, start + n):
                problems.append(("nan in window: " if "non-finite" in reason else "malformed input: ")
                                + f"{sensing} {reason}")
            layout_problem = self._layout_problem(ar, i)
            if layout_problem:
                problems.append(layout_problem)
                continue
            present = data[state == PRESENT]
            if sensing == CAMERA:
                hidden = np.isnan(present[:, 0::2]).sum(axis=0)
                ids = [c[:-2] for c in ring.channels[0::2]]  # "m07_x" -> "m07"
                lost = [f"{m} ({k}/{n} frames)" for m, k in zip(ids, hidden.tolist()) if k]
                if lost:
                    problems.append("markers not visible in window: " + ", ".join(lost))
            else:
                sat = (np.abs(present) >= self.saturation_v).any(axis=0)
                if sat.any():
                    problems.append("saturated: " + ", ".join(c for c, s in zip(ring.channels, sat) if s))
            arrays.append((data, ring))
        stamp = max(last_ns)
        base = dict(trial_id=w.trial_id, stamp_ns=stamp, model_id=ar.model_id, sensing=ar.sensing,
                    representation=ar.representation)
        if problems:
            self.counters.trials_failed += 1
            return WindowResult(status="; ".join(problems), **base)
        return self._decode(ar, arrays, base)

    def _decode(self, ar: ActiveReadout, arrays, base: dict) -> WindowResult:
        ro = ar.readout
        t0 = time.perf_counter()
        try:
            trials = tuple(
                Trial(data, lay.sample_rate, ring.channels, trial_id=base["trial_id"],
                      sensing=lay.sensing)
                for (data, ring), lay in zip(arrays, ro.layout))
            y = ro.predict_one(trials[0] if len(trials) == 1 else trials)
            dec = ar.candidates.decode(y)
        except S2LError as exc:  # e.g. a model/stream mismatch the checks above did not foresee
            self.counters.trials_failed += 1
            return WindowResult(status=f"readout failed: {exc}", **base)
        compute_ms = (time.perf_counter() - t0) * 1e3
        c = self.counters
        c.trials_estimated += 1
        c.last_compute_ms = compute_ms
        return WindowResult(
            status="ok", output=np.asarray(y, dtype=np.float64), label=dec.labels[0],
            offset=float(y[0]) if ar.is_bar else math.nan, target_labels=dec.candidates,
            target_distances=dec.distances[0],
            margin=float(dec.margin[0]) if len(dec.candidates) > 1 else math.nan,
            compute_ms=compute_ms, **base)


__all__ = [
    "BENDING", "CAMERA", "SENSINGS", "NO_READOUT", "SampleRing", "ActiveReadout", "WindowResult",
    "OpenWindow", "InferenceEngine", "load_active_readout", "marker_channel_names", "stamp_ns",
    "model_id_of",
]

"""One sensing stream's samples by absolute sample index: what the window cutter
(``windows.py``) stores blocks in and cuts windows from, live (a ring of ``buffer_s`` seconds)
and offline (a ring holding a whole bag's stream).

Each sample has a state: present, missing (a gap in the index: never interpolated) or dropped
(its block was unusable; the reason is kept). A small block index maps time to sample index:
sample k of a block was taken at ``stamp + k / rate``. The index keeps every block as it was
received, also one longer than the ring (only its newest ``capacity`` samples are stored), so a
time always maps to the index of the sample actually taken then; whether that sample is still
held is ``oldest <= index < next_index``.
"""
from __future__ import annotations

import bisect
import math
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from s2l_common.contract import STAMP_TOLERANCE_NS

# Dropped-block reasons kept per ring (older ones are forgotten first).
MAX_DROPPED_NOTES = 1000

# Per-sample state in a ring.
MISSING, PRESENT, DROPPED = 0, 1, 2

# A gap of more than this many seconds of samples is an index jump, never samples lost.
MAX_LOST_S = 3600.0


class SampleRing:
    """The last ``capacity_s`` seconds of one stream, addressed by absolute sample index.

    Args:
        sensing: the stream's name (``BENDING``, ``CAMERA``), used in problem texts.
        capacity_s: how much of the stream is held, in seconds at the stream's rate.
        capacity: hold exactly this many samples instead (e.g. a whole bag's stream).

    Storage is allocated on the first sample (channel count and rate come from the stream). A
    change of channel names or sample rate, or a sample index that goes backwards (the source
    restarted, or a bag is replayed again), clears the ring: its old samples cannot belong to
    the same acquisition.

    A forward step of the index is a gap. It counts as ``samples_lost`` when the stamps allow
    that many samples in the time that passed; a step the time cannot hold (a corrupt or
    re-based counter: 2**62 samples in 20 ms) counts as one of ``index_jumps`` and loses no
    samples, so the count stays a count of samples.
    """

    def __init__(self, sensing: str, capacity_s: float = 0.0, capacity: int | None = None):
        self.sensing = sensing
        self.capacity_s = float(capacity_s)
        self._fixed_capacity = capacity
        self.channels: tuple[str, ...] = ()
        self.rate = 0.0
        self.capacity = 0
        self.data = np.zeros((0, 0), np.float32)
        self.state = np.zeros(0, np.uint8)
        self.next_index: int | None = None  # one past the newest index received
        self.oldest = 0                         # oldest index still held
        self.first_index: int | None = None  # first index received since the last reset
        # Block index for time <-> sample index: first index, stamp, count (sorted by index).
        self._firsts: list[int] = []
        self._stamps: list[int] = []
        self._counts: list[int] = []
        # first -> (n, reason, kind): blocks dropped, kind "nan" or "malformed"
        self._dropped: OrderedDict[int, tuple[int, str, str]] = OrderedDict()
        self.gaps = 0
        self.samples_lost = 0
        self.index_jumps = 0
        self.resets = 0

    # -- ingestion -------------------------------------------------------------------------

    @property
    def empty(self) -> bool:
        return self.next_index is None

    def _reset(self, channels: tuple[str, ...], rate: float) -> None:
        self.channels, self.rate = channels, rate
        self.capacity = self._fixed_capacity or max(1, int(math.ceil(self.capacity_s * rate)))
        self.data = np.zeros((self.capacity, len(channels)), np.float32)
        self.state = np.zeros(self.capacity, np.uint8)
        self.next_index = None
        self.oldest = 0
        self.first_index = None
        self._firsts, self._stamps, self._counts = [], [], []
        self._dropped.clear()

    def prepare(self, first: int, channels: Sequence[str], rate: float) -> str | None:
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

    def add(self, first: int, stamp: int, samples: np.ndarray | None, n: int,
            dropped_reason: str = "", dropped_kind: str = "nan") -> None:
        """Store ``n`` samples from index ``first`` (block stamp = time of sample ``first``).

        ``samples=None`` records a dropped block: its indices are marked DROPPED with the reason,
        so a window containing them says why instead of reporting a plain gap. A block longer
        than the ring stores only its newest ``capacity`` samples; the block index keeps the
        whole block (``first``, ``stamp``, ``n``), so its older samples are "received but no
        longer held" (before :attr:`oldest`) and never found at another sample's time.
        """
        cap = self.capacity
        if self.next_index is None:
            self.oldest = self.first_index = first
        elif first > self.next_index:
            self.gaps += 1
            if self._time_allows(first - self.next_index, stamp):
                self.samples_lost += first - self.next_index
            else:
                self.index_jumps += 1
            lo = max(self.next_index, first - cap)
            self._fill_state(lo, first, MISSING)
        end = first + n
        kept = max(first, end - cap)   # the oldest of the block's samples that fits
        pos = kept % cap
        head = min(end - kept, cap - pos)
        if samples is not None:
            samples = samples[kept - first:]
            self.data[pos:pos + head] = samples[:head]
            self.data[:end - kept - head] = samples[head:]
            self._fill_state(kept, end, PRESENT)
        else:
            self._fill_state(kept, end, DROPPED)
            self._dropped[first] = (n, dropped_reason, dropped_kind)
        self.next_index = end
        self.oldest = max(self.oldest, end - cap)
        self._firsts.append(first)
        self._stamps.append(stamp)
        self._counts.append(n)
        self._prune()

    def _time_allows(self, gap: int, stamp: int) -> bool:
        """Whether ``gap`` samples fit between the end of the newest block and ``stamp``.

        Generous (twice the time's worth plus two blocks): clocks jitter and a DAQ restart
        estimates its gap from the clock; only a step far beyond the time is a jump. More than
        MAX_LOST_S of samples at once is a jump whatever the stamps say (a stamp can be corrupt
        too; the offline reader calls such a counter corrupt as well).
        """
        if not self.rate > 0:
            return True
        if gap > MAX_LOST_S * self.rate:
            return False
        if not self._stamps:
            return True
        end_ns = self._stamps[-1] + self._counts[-1] * 1e9 / self.rate   # when next_index was due
        elapsed = max(0.0, (stamp - end_ns) * self.rate / 1e9)
        return gap <= 2 * elapsed + 2 * self._counts[-1] + 1

    def note_dropped(self, first: int, reason: str, kind: str = "malformed") -> None:
        """Remember a block dropped without storing anything (its header is not trusted)."""
        self._dropped[first] = (1, reason, kind)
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
            first, (n, _, _) = next(iter(self._dropped.items()))
            if first + n > self.oldest:
                break
            self._dropped.popitem(last=False)

    # -- queries ---------------------------------------------------------------------------

    @property
    def first_stamp_ns(self) -> int | None:
        """Stamp of the oldest block still indexed (None while empty)."""
        return self._stamps[0] if self._stamps else None

    def index_at_or_after(self, t: int) -> int | None:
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

    def window(self, start: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Copies of (samples (n, C) float32, per-sample state (n,)) of indices start..start+n-1."""
        cap = self.capacity
        pos = start % cap
        if pos + n <= cap:
            return self.data[pos:pos + n].copy(), self.state[pos:pos + n].copy()
        head = cap - pos
        return (np.concatenate([self.data[pos:], self.data[:n - head]]),
                np.concatenate([self.state[pos:], self.state[:n - head]]))

    def dropped_in(self, start: int, end: int) -> list[tuple[int, int, str, str]]:
        """Dropped blocks overlapping indices [start, end): (first, n, reason, kind)."""
        return [(f, n, r, k) for f, (n, r, k) in self._dropped.items() if f < end and f + n > start]


__all__ = ["SampleRing", "MISSING", "PRESENT", "DROPPED", "MAX_DROPPED_NOTES"]

"""One trial's window cut from a bag's stream: the window cutter (``s2l_inference.windows``, the code
the live engine uses) plus the rules only a recorded trial has.

* The window starts at the first sample at or after ``t0 = SHAKE_END + delay`` and has
  ``round_half_up(window_s * fs)`` samples (``windows``); it is checked like a live window
  (gaps, dropped NaN / malformed blocks, invisible markers, saturation) and a finding is an error
  that names the trial and carries the live status text.
* The trial's recording ends at ``limit`` (its WINDOW_END, else the next trial's SHAKE_START,
  else the end of the stream): a window needing samples beyond it is a ``WindowError``
  (live, the engine would read into the next trial).
* ``window=None`` takes the whole recorded ringdown from ``t0`` to ``limit``.
"""
from __future__ import annotations

from typing import Any

from ..core.errors import S2LDataError, WindowError
from ..core.trials import Trial, WindowSpec
from ..windows import SATURATION_V, Window, cut_window, window_samples
from .bag_streams import Stream
from .errors import BadWindowError, TrialGapError

SKIP_HINT = "pass --skip-bad-trials to leave such trials out"


def _refuse(w: Window, tid: str, bag: str) -> S2LDataError:
    """The error for a window with problems: the first problem's kind picks the class, the text
    is the live engine's status (every problem)."""
    first = w.problems[0]
    where = f"trial {tid} in bag {bag}"
    if first.kind == "before_buffer":
        return WindowError(f"{where}: {w.status}: the {w.sensing} recording starts after SHAKE_END "
                           "+ delay; use a larger --delay")
    if first.kind == "gap":
        into = first.offset / w.rate
        return TrialGapError(f"{where}: {w.sensing} samples are missing inside the window ({w.status}; "
                             f"the first {into:.3f} s into it); re-record the trial, or {SKIP_HINT}")
    return BadWindowError(f"{where}: {w.status}; re-record the trial, or {SKIP_HINT}")


def cut_trial(stream: Stream, tid: str, bag: str, t0: int, limit: int | None,
              window: WindowSpec | None, label: Any, container: str, mass: float | None,
              meta: dict[str, Any], saturation_v: float = SATURATION_V) -> Trial:
    """The window (or the whole ringdown) of one stream of one trial, as a core Trial.

    Args:
        stream: the bag's stream (``bag_streams.Stream``).
        tid: the trial id (for messages and the Trial).
        bag: the bag path (for messages).
        t0: SHAKE_END + delay [ns].
        limit: the end of the trial's recording [ns]; None: the end of the stream.
        window: the observation window; None: the whole ringdown.
        label, container, mass: the trial's metadata.
        meta: extra metadata for the Trial (``first_counter``, the ring index of the first
            sample, and ``first_sample_ns``, its acquisition time, are added).
        saturation_v: gauge magnitude that counts as saturated.

    Returns:
        The Trial (``data`` the window's samples as float64).

    Raises:
        WindowError: no samples after t0, the trial's recording is shorter than the window, or
            the window starts before the stream.
        TrialGapError: samples are missing inside the window.
        BadWindowError: the window fails another check (NaN, malformed input, saturation,
            invisible markers).
    """
    ring = stream.ring
    start = ring.index_at_or_after(t0)
    end = ring.index_at_or_after(limit) if limit is not None else None
    if end is None:   # the limit is past the stream's end: the stream ends the recording
        end = ring.next_index
    available = 0 if start is None else max(end - start, 0)
    n = available if window is None else window_samples(window.window_s, stream.sample_rate)
    if available < 1 or n < 1:
        raise WindowError(f"trial {tid} in bag {bag}: no {stream.sensing} samples after SHAKE_END "
                          "+ delay; record the ringdown")
    # The part of the window that was recorded is checked first: a gap there is the true cause
    # even when the recording is also too short.
    w = cut_window(ring, start, min(n, available), saturation_v=saturation_v)
    if w.problems:
        raise _refuse(w, tid, bag)
    if n > available:
        have = available / stream.sample_rate
        ends = "its WINDOW_END" if limit is not None else "the end of the recording"
        raise WindowError(
            f"trial {tid} in bag {bag}: the {window.window_s:g} s {stream.sensing} window needs "
            f"{n} samples at {stream.sample_rate:g} Hz from SHAKE_END + {window.delay_s:g} s, but "
            f"only {available} ({have:.3f} s) were recorded before {ends}; use --window <= "
            f"{have:.3f} (or a smaller --delay), or record a longer ringdown")
    try:
        return Trial(w.data, stream.sample_rate, stream.channels, trial_id=tid, sensing=stream.sensing,
                     container=container or "", payload_mass_g=mass, label=label, shake_end_s=0.0,
                     window=window, meta=dict(meta, first_counter=int(start),
                                                  first_sample_ns=int(ring.time_of(start))))
    except S2LDataError as exc:
        raise S2LDataError(f"bag {bag}: {exc} ({SKIP_HINT})") from None


__all__ = ["cut_trial", "SKIP_HINT"]


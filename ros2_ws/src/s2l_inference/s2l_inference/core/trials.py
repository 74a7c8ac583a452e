"""Trials (one shake-and-ringdown recording) and observation windows.

A :class:`Trial` is a ``(T, C)`` float64 array plus what is needed to interpret it: sample rate,
channel names, and the metadata the paper's protocols group by (trial id, sensing, container,
payload mass, label). The observation window of the paper (Sec. 2.3: "the selected 3-second
window") starts at the end of the shake plus a configurable delay. A window that runs past the
end of the recording is an error: silently truncating it would change the dynamic summary (early
and late fractions are fractions of the *window*) and the raw frame count without any trace.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .errors import S2LConfigError, S2LDataError, WindowError

Label = str | int


def round_half_up(x: float) -> int:
    """Round to the nearest integer, halves upwards (3.5 -> 4), tolerant to binary noise.

    Python's ``round`` rounds halves to even and ``0.35 * 10`` is ``3.4999999999999996`` in
    binary; sample counts must not depend on either accident, so we add a 1e-9 guard.
    """
    return int(math.floor(x + 0.5 + 1e-9))


def as_samples(x: Any, *, name: str = "trial", channels: Sequence[str] | None = None) -> np.ndarray:
    """Return ``x`` as a finite ``(T, C)`` float64 array or raise :class:`S2LDataError`.

    A 1-D input is one channel. Non-finite samples are rejected (with the position of the first
    one) because a single NaN would silently turn every statistic and weight into NaN.
    """
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise S2LDataError(
            f"{name}: samples are not a numeric (T, C) array ({exc}); pass a 2-D float array "
            "with one row per frame and one column per channel") from None
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise S2LDataError(
            f"{name}: expected a (T, C) array (frames x channels), got shape {a.shape}")
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise S2LDataError(f"{name}: empty sample array of shape {a.shape}")
    if not np.isfinite(a).all():
        bad = ~np.isfinite(a)
        t, c = np.argwhere(bad)[0]
        cname = f"'{channels[c]}'" if channels is not None and c < len(channels) else str(c)
        raise S2LDataError(
            f"{name}: {int(bad.sum())} non-finite sample(s) (NaN/inf), first at frame {t}, "
            f"channel {cname}; repair or drop this trial (e.g. re-record it, or interpolate a "
            "dropped sample before windowing) - the readout never ignores them silently")
    return a


@dataclass(frozen=True)
class WindowSpec:
    """Observation window: ``window_s`` seconds starting ``delay_s`` after the shake end."""

    window_s: float = 3.0
    delay_s: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.window_s) and self.window_s > 0):
            raise S2LConfigError(f"window_s must be a positive number of seconds, got {self.window_s!r}")
        if not math.isfinite(self.delay_s):
            raise S2LConfigError(f"delay_s must be finite, got {self.delay_s!r}")

    def n_frames(self, sample_rate: float) -> int:
        """Frames in the window at ``sample_rate``: ``round_half_up(window_s * sample_rate)``."""
        return round_half_up(self.window_s * sample_rate)

    def to_dict(self) -> dict:
        """The window as plain data; the inverse of :meth:`from_dict`."""
        return {"window_s": float(self.window_s), "delay_s": float(self.delay_s)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> WindowSpec:
        """The window from :meth:`to_dict`'s output ("delay_s" optional, default 0)."""
        return cls(window_s=float(d["window_s"]), delay_s=float(d.get("delay_s", 0.0)))


@dataclass(frozen=True, eq=False)
class Trial:
    """One recorded trial.

    ``data`` is ``(T, C)`` (frames x channels); ``shake_end_s`` is the time of the end of the
    shake measured from ``data[0]`` (0 for an already windowed trial that starts at the shake
    end). ``window`` is set by :func:`window_trial` so a model can record how its inputs were cut.
    ``payload_mass_g`` is in grams. ``label`` is the class / position label ("coor1", "+2", ...).
    The array is not copied; do not modify it after building the trial.
    """

    data: np.ndarray
    sample_rate: float
    channels: tuple[str, ...] = ()
    trial_id: str = ""
    sensing: str = ""
    container: str = ""
    payload_mass_g: float | None = None
    label: Label | None = None
    shake_end_s: float = 0.0
    window: WindowSpec | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        name = f"trial '{self.trial_id}'" if self.trial_id else "trial"
        chans = tuple(str(c) for c in self.channels)
        data = as_samples(self.data, name=name, channels=chans or None)
        fs = float(self.sample_rate)
        if not (math.isfinite(fs) and fs > 0):
            raise S2LDataError(f"{name}: sample_rate must be a positive number of Hz, got {self.sample_rate!r}")
        if not chans:
            chans = tuple(f"ch{i}" for i in range(data.shape[1]))
        if len(chans) != data.shape[1]:
            raise S2LDataError(
                f"{name}: {len(chans)} channel names for {data.shape[1]} data columns; give one "
                "name per column, in column order")
        if len(set(chans)) != len(chans):
            dup = sorted({c for c in chans if chans.count(c) > 1})
            raise S2LDataError(f"{name}: duplicate channel names {dup}; channel names must be unique")
        if not math.isfinite(float(self.shake_end_s)):
            raise S2LDataError(f"{name}: shake_end_s must be finite, got {self.shake_end_s!r}")
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "sample_rate", fs)
        object.__setattr__(self, "channels", chans)
        object.__setattr__(self, "shake_end_s", float(self.shake_end_s))

    @property
    def n_frames(self) -> int:
        """T, the number of frames."""
        return int(self.data.shape[0])

    @property
    def n_channels(self) -> int:
        """C, the number of channels."""
        return int(self.data.shape[1])

    @property
    def duration_s(self) -> float:
        """The trial's length in seconds, T / sample_rate."""
        return self.n_frames / self.sample_rate

    def replace(self, **changes: Any) -> Trial:
        """A copy with ``changes`` applied (validated again)."""
        return replace(self, **changes)


def window_trial(trial: Trial, window_s: float = 3.0, delay_s: float = 0.0) -> Trial:
    """Cut the observation window: ``window_s`` seconds from ``shake_end_s + delay_s``.

    The first frame is ``round_half_up((shake_end_s + delay_s) * fs)`` and the window has
    ``round_half_up(window_s * fs)`` frames. Raises :class:`WindowError` if it does not fit.
    """
    spec = WindowSpec(window_s=float(window_s), delay_s=float(delay_s))
    fs = trial.sample_rate
    name = f"trial '{trial.trial_id}'" if trial.trial_id else "trial"
    start_s = trial.shake_end_s + spec.delay_s
    if start_s < -0.5 / fs:
        raise WindowError(
            f"{name}: window would start {start_s:.4f} s before the first sample "
            f"(shake end at {trial.shake_end_s:.4f} s, delay {spec.delay_s:.4f} s); use a delay "
            f">= {-trial.shake_end_s:.4f} s")
    i0 = max(round_half_up(start_s * fs), 0)
    n = spec.n_frames(fs)
    if n < 1:
        raise WindowError(f"{name}: window_s={spec.window_s} s is shorter than one frame at {fs:g} Hz")
    if i0 + n > trial.n_frames:
        raise WindowError(
            f"{name}: the {spec.window_s:g} s window starting {start_s:.4f} s after the first "
            f"sample needs frames {i0}..{i0 + n - 1}, but the trial has only {trial.n_frames} "
            f"frames ({trial.duration_s:.4f} s at {fs:g} Hz), {i0 + n - trial.n_frames} short; "
            "use a shorter window_s or delay_s, or record longer after the shake")
    return replace(
        trial,
        data=trial.data[i0:i0 + n],
        shake_end_s=trial.shake_end_s - i0 / fs,
        window=spec,
    )


def window_trials(trials: Sequence[Any], window_s: float = 3.0, delay_s: float = 0.0) -> list:
    """Window a list of trials; a multi-stream trial (tuple of :class:`Trial`) is windowed per stream."""
    out = []
    for t in trials:
        if isinstance(t, Trial):
            out.append(window_trial(t, window_s, delay_s))
        elif isinstance(t, (tuple, list)) and t and all(isinstance(s, Trial) for s in t):
            out.append(tuple(window_trial(s, window_s, delay_s) for s in t))
        else:
            raise S2LDataError(
                "windowing needs Trial objects (sample rate and shake end); got "
                f"{type(t).__name__}")
    return out


__all__ = ["Trial", "WindowSpec", "window_trial", "window_trials", "as_samples", "round_half_up"]

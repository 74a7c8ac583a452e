"""Trial representations: the dynamic summary xi, raw frames, and multi-stream fusion.

Two representations from the paper:

* ``summary`` (eq. ``eq-summary``): per channel ``[mu_F, sigma_F, mu_E, sigma_E, mu_L, sigma_L,
  mu_L - mu_E, r]`` over the full window F, the early part E (first ``round(early * T)`` frames)
  and the late part L (last ``round(late * T)`` frames); sigma is the population std (ddof=0),
  r the RMS of the signal itself (not de-meaned). The vector is channel-major:
  ``xi[8*c + j]`` is statistic j of channel c.
* ``raw`` (eqs. ``eq-readout-training``/``eq-linear-readout``): every frame is a row.

Fusion of several sensing streams of one trial (e.g. camera + bending):

* summary: xi of each stream at its own sample rate, concatenated in stream order - no
  resampling is needed because xi is a per-trial vector;
* raw: the faster streams are resampled onto the frames of the slowest stream by averaging the
  fast samples inside each slow frame's interval ``[t_k - 0.5/fs, t_k + 0.5/fs)`` (a boxcar
  anti-alias filter + decimation; for equal rates it is the identity), then channels are
  concatenated. Interpolating point samples instead would alias the fast stream's ringdown.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import S2LConfigError, S2LDataError
from .trials import Trial, as_samples, round_half_up

#: the two representations of a trial a readout is fitted on
REPRESENTATIONS = ("summary", "raw")
SUMMARY_STATS: tuple[str, ...] = (
    "mean", "std", "early_mean", "early_std", "late_mean", "late_std", "drift", "rms")
N_SUMMARY = len(SUMMARY_STATS)


def segment_lengths(n_frames: int, early: float = 0.35, late: float = 0.35) -> tuple[int, int]:
    """Frame counts of the early and late parts: ``round_half_up(fraction * T)``."""
    for nm, fr in (("early", early), ("late", late)):
        if not (isinstance(fr, (int, float, np.floating)) and 0.0 < float(fr) <= 1.0):
            raise S2LConfigError(f"{nm} fraction must be in (0, 1], got {fr!r}")
    ne = round_half_up(float(early) * n_frames)
    nl = round_half_up(float(late) * n_frames)
    if ne < 1 or nl < 1:
        raise S2LDataError(
            f"a {n_frames}-frame window is too short for early={early}, late={late} "
            f"(early part {ne} frames, late part {nl} frames); use a longer window")
    return ne, nl


_ONES = np.ones(0)


def _ones(n: int) -> np.ndarray:
    global _ONES
    if _ONES.size < n:
        _ONES = np.ones(max(n, 2 * _ONES.size))
    return _ONES[:n]


def _seg_stats(seg: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """(n, mean, sum of squared deviations) per column, two-pass.

    Column sums go through a matrix-vector product, which is several times faster than a strided
    axis-0 reduction.
    """
    n = seg.shape[0]
    ones = _ones(n)
    m = (ones @ seg) / n
    d = seg - m
    return n, m, ones @ (d * d)


def _combine(a: tuple[int, np.ndarray, np.ndarray], b: tuple[int, np.ndarray, np.ndarray]):
    """Merge two disjoint segments' (n, mean, M2) exactly (Chan et al.'s parallel formula)."""
    na, ma, qa = a
    nb, mb, qb = b
    n = na + nb
    delta = mb - ma
    return n, ma + delta * (nb / n), qa + qb + delta * delta * (na * nb / n)


def _summary_one(x: np.ndarray, ne: int, nl: int) -> np.ndarray:
    """The dynamic summary xi of one validated (T, C) window -> (8*C,).

    Early, middle and late segments are each reduced once (two-pass) and merged into the
    full-window mean and variance; RMS^2 = variance + mean^2 (no cancellation: both >= 0).
    """
    t, c = x.shape
    early = _seg_stats(x[:ne])
    late = _seg_stats(x[t - nl:])
    if ne + nl < t:
        _, m_f, q_f = _combine(_combine(early, _seg_stats(x[ne:t - nl])), late)
    elif ne + nl == t:
        _, m_f, q_f = _combine(early, late)
    else:  # overlapping early/late parts (fractions sum > 1): reduce the full window directly
        _, m_f, q_f = _seg_stats(x)
    v_f = q_f / t
    out = np.empty((c, N_SUMMARY))
    out[:, 0] = m_f
    out[:, 1] = np.sqrt(v_f)
    out[:, 2] = early[1]
    out[:, 3] = np.sqrt(early[2] / ne)
    out[:, 4] = late[1]
    out[:, 5] = np.sqrt(late[2] / nl)
    out[:, 6] = late[1] - early[1]
    out[:, 7] = np.sqrt(v_f + m_f * m_f)
    return out.ravel()


def dynamic_summary(x: Any, early: float = 0.35, late: float = 0.35) -> np.ndarray:
    """Dynamic summary xi (paper eq. ``eq-summary``) of one ``(T, C)`` window -> ``(8*C,)``.

    ``x`` may be an array (1-D = one channel) or a :class:`Trial`. See the module docstring for
    the statistic order; it is channel-major.
    """
    a = x.data if isinstance(x, Trial) else as_samples(x, name="dynamic_summary input")
    ne, nl = segment_lengths(a.shape[0], early, late)
    return _summary_one(a, ne, nl)


def summary_matrix(arrays: Sequence[np.ndarray], early: float = 0.35, late: float = 0.35) -> np.ndarray:
    """The dynamic summary xi of many validated (T, C) arrays -> (N, 8*C)."""
    lengths: dict = {}
    rows = []
    for a in arrays:
        t = a.shape[0]
        if t not in lengths:
            lengths[t] = segment_lengths(t, early, late)
        rows.append(_summary_one(a, *lengths[t]))
    return np.array(rows)


def summary_feature_names(channels: Sequence[str]) -> list[str]:
    """Names of xi's features, "<channel>:<statistic>", in xi's (channel-major) order."""
    return [f"{c}:{s}" for c in channels for s in SUMMARY_STATS]


# ----------------------------------------------------------------------------------------------
# Input normalisation: arrays, Trials, and multi-stream trials (tuples of Trials).


@dataclass(frozen=True)
class StreamLayout:
    """What a model needs to know about one input stream to check later inputs against it."""

    sensing: str
    channels: tuple[str, ...] | None
    sample_rate: float | None
    n_channels: int

    def to_dict(self) -> dict:
        """The layout as plain data (model file metadata); the inverse of :meth:`from_dict`."""
        return {
            "sensing": self.sensing,
            "channels": list(self.channels) if self.channels is not None else None,
            "sample_rate": self.sample_rate,
            "n_channels": self.n_channels,
        }

    @classmethod
    def from_dict(cls, d: dict) -> StreamLayout:
        """The layout from :meth:`to_dict`'s output."""
        ch = d.get("channels")
        sr = d.get("sample_rate")
        return cls(sensing=str(d.get("sensing", "")),
                   channels=tuple(str(c) for c in ch) if ch is not None else None,
                   sample_rate=float(sr) if sr is not None else None,
                   n_channels=int(d["n_channels"]))


@dataclass(frozen=True, eq=False)
class Prepared:
    """One validated trial: one finite float64 array per stream plus the stream layout."""

    arrays: tuple[np.ndarray, ...]
    layout: tuple[StreamLayout, ...]
    trial_id: str | None
    label: Any
    window: Any

    @property
    def n_frames(self) -> tuple[int, ...]:
        return tuple(a.shape[0] for a in self.arrays)


def _is_multistream(t: Any) -> bool:
    return isinstance(t, (tuple, list)) and len(t) > 0 and all(isinstance(s, Trial) for s in t)


def prepare_one(t: Any, index: int = 0) -> Prepared:
    if isinstance(t, Prepared):
        return t
    if isinstance(t, Trial):
        lay = StreamLayout(t.sensing, t.channels, t.sample_rate, t.n_channels)
        return Prepared((t.data,), (lay,), t.trial_id or None, t.label, t.window)
    if _is_multistream(t):
        arrays = tuple(s.data for s in t)
        layout = tuple(StreamLayout(s.sensing, s.channels, s.sample_rate, s.n_channels) for s in t)
        ids = {s.trial_id for s in t if s.trial_id}
        labels = {str(s.label) for s in t if s.label is not None}
        if len(ids) > 1 or len(labels) > 1:
            raise S2LDataError(
                f"trial {index}: the streams of one fused trial disagree (trial ids {sorted(ids)}, "
                f"labels {sorted(labels)}); fuse only streams recorded in the same trial")
        return Prepared(arrays, layout, next(iter(ids)) if ids else None, t[0].label, t[0].window)
    a = as_samples(t, name=f"trial {index}")
    return Prepared((a,), (StreamLayout("", None, None, a.shape[1]),), None, None, None)


def layout_mismatch(expected: Sequence[StreamLayout], got: Sequence[StreamLayout]) -> str | None:
    """Human-readable description of how ``got`` differs from ``expected`` (None if compatible).

    Names and rates are compared only when both sides know them (bare arrays carry neither).
    """
    if len(expected) != len(got):
        return f"{len(expected)} sensing stream(s) expected, got {len(got)}"
    for i, (e, g) in enumerate(zip(expected, got)):
        tag = f"stream {i}" + (f" ({e.sensing})" if e.sensing else "")
        if e.channels is not None and g.channels is not None:
            msg = describe_channel_mismatch(e.channels, g.channels)
            if msg:
                return f"{tag}: {msg}"
        elif e.n_channels != g.n_channels:
            return f"{tag}: {e.n_channels} channels expected, got {g.n_channels}"
        if e.sample_rate is not None and g.sample_rate is not None and not np.isclose(
                e.sample_rate, g.sample_rate, rtol=1e-9, atol=0.0):
            return (f"{tag}: sample rate {e.sample_rate:g} Hz expected, got {g.sample_rate:g} Hz; "
                    "resample the stream or retrain at this rate")
    return None


def describe_channel_mismatch(expected: Sequence[str], got: Sequence[str]) -> str | None:
    """How channel names ``got`` differ from ``expected`` (missing, extra, reordered); None if equal."""
    expected, got = list(expected), list(got)
    if expected == got:
        return None
    missing = [c for c in expected if c not in got]
    extra = [c for c in got if c not in expected]
    if len(expected) != len(got) or missing or extra:
        parts = [f"{len(expected)} channels expected, got {len(got)}"]
        if missing:
            parts.append(f"missing {missing}")
        if extra:
            parts.append(f"unexpected {extra}")
        return "; ".join(parts) + "; feed exactly the channels the model was trained on"
    pos = [i for i, (a, b) in enumerate(zip(expected, got)) if a != b]
    i = pos[0]
    return (f"same channels in a different order (first difference at column {i}: expected "
            f"'{expected[i]}', got '{got[i]}'); reorder the columns to {expected}")


#: a feature whose training std is <= this times its largest training magnitude is constant
#: (the constant-feature rule of readout.py: scale 1, weight 0)
CONSTANT_RTOL = 1e-10


def normalisation(mean: np.ndarray, std: np.ndarray, maxabs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Apply the constant-feature rule -> (scale, active)."""
    active = std > CONSTANT_RTOL * maxabs
    return np.where(active, std, 1.0), active


def prepare(trials: Sequence[Any], *, what: str = "trials") -> list[Prepared]:
    """Validate a list of trial-likes and check that they all share one stream layout."""
    if isinstance(trials, np.ndarray) and trials.ndim == 3:
        trials = list(trials)
    if isinstance(trials, (Trial, np.ndarray)):
        raise S2LDataError(f"{what}: expected a list of trials, got a single trial; wrap it in a list")
    out = [prepare_one(t, i) for i, t in enumerate(trials)]
    if out:
        ref = out[0].layout
        for i, p in enumerate(out[1:], start=1):
            msg = layout_mismatch(ref, p.layout)
            if msg:
                raise S2LDataError(
                    f"{what}: trial {i} does not match trial 0: {msg}; all trials must have the "
                    "same channels (count, names and order) and sample rates")
    return out


# ----------------------------------------------------------------------------------------------
# Fusion and the two representations.


def _bin_mean_resample(x: np.ndarray, fs_in: float, n_out: int, fs_out: float) -> np.ndarray:
    """Average the samples of ``x`` (at ``fs_in``) inside each output frame's interval."""
    t_in = np.arange(x.shape[0]) / fs_in
    edges = (np.arange(n_out + 1) - 0.5) / fs_out
    idx = np.searchsorted(t_in, edges, side="left")
    counts = np.diff(idx)
    out = np.empty((n_out, x.shape[1]))
    ok = counts > 0
    if ok.any():
        xt = x[: idx[-1]]
        starts = idx[:-1][ok]
        out[ok] = np.add.reduceat(xt, starts, axis=0) / counts[ok][:, None]
    if not ok.all():  # only past the end of a slightly shorter fast stream
        t_out = np.arange(n_out)[~ok] / fs_out
        out[~ok] = np.column_stack([np.interp(t_out, t_in, x[:, j]) for j in range(x.shape[1])])
    return out


def fuse_arrays(arrays: Sequence[np.ndarray], rates: Sequence[float | None], *, name: str = "trial") -> np.ndarray:
    """Raw fusion: resample every stream onto the slowest stream's frames, concatenate channels."""
    if len(arrays) == 1:
        return arrays[0]
    if any(r is None for r in rates):
        raise S2LDataError(f"{name}: fusing streams needs their sample rates; pass Trial objects")
    k = int(np.argmin(rates))
    fs0, n0 = float(rates[k]), arrays[k].shape[0]
    dur0 = n0 / fs0
    cols = []
    for a, fs in zip(arrays, rates):
        dur = a.shape[0] / fs
        if abs(dur - dur0) > 1.0 / fs0 + 1e-9:
            raise S2LDataError(
                f"{name}: streams are not aligned (they cover {dur0:.4f} s and {dur:.4f} s); "
                "window every stream of a trial with the same window_s and delay_s")
        cols.append(a if (fs == fs0 and a.shape[0] == n0) else _bin_mean_resample(a, fs, n0, fs0))
    return np.hstack(cols)


def fuse_raw(streams: Sequence[Trial]) -> Trial:
    """Fuse the streams of one trial into a single :class:`Trial` at the slowest stream's rate.

    Channel names become ``"<sensing>/<channel>"`` (``"s<i>/<channel>"`` without sensing).
    """
    if not _is_multistream(streams):
        raise S2LDataError("fuse_raw expects a non-empty sequence of Trial objects")
    p = prepare_one(tuple(streams))
    data = fuse_arrays(p.arrays, [s.sample_rate for s in streams], name=f"trial '{p.trial_id}'")
    k = int(np.argmin([s.sample_rate for s in streams]))
    names = tuple(f"{s.sensing or f's{i}'}/{c}" for i, s in enumerate(streams) for c in s.channels)
    base = streams[k]
    sensing = "+".join(s.sensing or f"s{i}" for i, s in enumerate(streams))
    return base.replace(data=data, channels=names, sensing=sensing)


def raw_frames(p: Prepared) -> np.ndarray:
    """The raw representation's frames of one prepared trial (its streams fused, :func:`fuse_arrays`)."""
    return fuse_arrays(p.arrays, [s.sample_rate for s in p.layout], name=f"trial '{p.trial_id}'")


def summary_features(prepared: Sequence[Prepared], early: float = 0.35, late: float = 0.35) -> np.ndarray:
    """(N, D) matrix of xi; multi-stream trials get xi of each stream concatenated."""
    n_streams = len(prepared[0].arrays)
    blocks = [summary_matrix([p.arrays[s] for p in prepared], early, late) for s in range(n_streams)]
    return blocks[0] if n_streams == 1 else np.hstack(blocks)


def layout_channels(layout: Sequence[StreamLayout]) -> list[str] | None:
    """The channel names over the streams ("<sensing>/<channel>" for several); None if unknown."""
    if any(s.channels is None for s in layout):
        return None
    if len(layout) == 1:
        return list(layout[0].channels)
    return [f"{s.sensing or f's{i}'}/{c}" for i, s in enumerate(layout) for c in s.channels]


def layout_sample_rate(layout: Sequence[StreamLayout]) -> float | None:
    """The streams' sample rate (several streams: the slowest); None if unknown."""
    rates = [s.sample_rate for s in layout]
    return rates[0] if len(rates) == 1 else (min(rates) if None not in rates else None)


def feature_names(layout: Sequence[StreamLayout], representation: str) -> list[str]:
    """Feature names of a representation ("summary": xi's, else the channels) over the streams.

    With several streams each name is prefixed with its stream's sensing ("<sensing>/<channel>").
    """
    names: list[str] = []
    multi = len(layout) > 1
    for i, s in enumerate(layout):
        chans = s.channels if s.channels is not None else tuple(f"ch{j}" for j in range(s.n_channels))
        if multi:
            chans = tuple(f"{s.sensing or f's{i}'}/{c}" for c in chans)
        names.extend(summary_feature_names(chans) if representation == "summary" else chans)
    return names


__all__ = [
    "SUMMARY_STATS", "dynamic_summary", "summary_matrix", "summary_feature_names",
    "segment_lengths", "fuse_raw", "fuse_arrays", "StreamLayout", "prepare", "raw_frames",
    "summary_features", "feature_names", "describe_channel_mismatch", "layout_mismatch",
    "REPRESENTATIONS", "layout_channels", "layout_sample_rate",
]

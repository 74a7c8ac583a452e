"""The checks a readout's state must pass to become a readout.

They check every metadata field's type and range, and its consistency with the other fields and
with the arrays.

A state is what :meth:`Readout.state` returns and a model file stores (``model_file.py``). The
file's checksums say its bytes are the ones written; these checks say that what was written is
a usable readout. :meth:`Readout.from_state` (so :meth:`Readout.load`) runs them before building
a readout and :meth:`Readout.save` before writing, so a file that is written loads and a state
that would not load is never written. The first problem found is one :class:`S2LDataError`
naming the field (``streams[0].sample_rate``, ``targets.labels``, array ``scale``), never a
readout that fails later in ``predict`` with a numpy broadcasting error.

Keys the readout does not use (a model file's format fields and checksums) are not checked here.
"""

from __future__ import annotations

import datetime as _dt
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .errors import S2LDataError
from .features import (
    N_SUMMARY,
    REPRESENTATIONS,
    StreamLayout,
    feature_names,
    layout_channels,
    layout_sample_rate,
    segment_lengths,
)
from .model_file import ARRAYS, CALIBRATION_ARRAYS, MOMENTS_ARRAYS

#: metadata fields of a state (:meth:`Readout.state`); ``window``, ``n_frames``, ``targets``
#: and a stream's ``channels`` / ``sample_rate`` may be null (not known at fit time). The
#: optional ``calibration`` (format 3; absent = null) is checked by :func:`_calibration`, the
#: optional ``moments`` and ``lineage`` (format 4; absent = null / empty) by :func:`_moments`.
FIELDS = ("library_version", "created_utc", "representation", "ridge", "early", "late", "window",
          "streams", "channels", "sample_rate", "n_frames", "n_features", "n_outputs",
          "feature_names", "targets", "train")

_SHA256 = re.compile(r"[0-9a-f]{64}")


def _bad(field: str, problem: str) -> S2LDataError:
    return S2LDataError(f"metadata field '{field}' {problem}")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


#: the largest count a field may give: JSON integers have no limit, floats (and so every
#: computation with a count) end at 2**53
MAX_COUNT = 2**53


def _is_number(v: Any) -> bool:
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:   # an integer no float can hold
        return False


def _int(field: str, value: Any, minimum: int) -> int:
    if not _is_int(value) or value < minimum:
        raise _bad(field, f"must be an integer >= {minimum}, got {value!r}")
    if value > MAX_COUNT:
        raise _bad(field, f"must be an integer <= 2**53, got {value!r}")
    return value


def _number(field: str, value: Any, *, positive: bool = False) -> float:
    if not _is_number(value) or value < 0 or (positive and value == 0):
        raise _bad(field, f"must be a finite number {'> 0' if positive else '>= 0'}, got {value!r}")
    return float(value)


def _text(field: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise _bad(field, f"must be a non-empty string, got {value!r}")
    return value


def _strings(field: str, value: Any) -> list[str]:
    """A list of distinct strings."""
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise _bad(field, f"must be a list of strings, got {value!r}")
    dup = sorted({v for v in value if value.count(v) > 1})
    if dup:
        raise _bad(field, f"repeats {dup}")
    return value


def _mapping(field: str, value: Any, keys: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise _bad(field, f"must be an object, got {value!r}")
    missing = [k for k in keys if k not in value]
    if missing:
        raise _bad(f"{field}.{missing[0]}", "is missing")
    return value


def _streams(value: Any) -> tuple[StreamLayout, ...]:
    if not isinstance(value, list) or not value:
        raise _bad("streams", f"must be a non-empty list of stream layouts, got {value!r}")
    out = []
    for i, s in enumerate(value):
        f = f"streams[{i}]"
        s = _mapping(f, s, ("sensing", "channels", "sample_rate", "n_channels"))
        if not isinstance(s["sensing"], str):
            raise _bad(f"{f}.sensing", f"must be a string, got {s['sensing']!r}")
        n = _int(f"{f}.n_channels", s["n_channels"], 1)
        ch = s["channels"]
        if ch is not None:
            ch = _strings(f"{f}.channels", ch)
            if len(ch) != n:
                raise _bad(f"{f}.channels", f"has {len(ch)} names but the stream has n_channels={n}")
        rate = s["sample_rate"]
        if rate is not None:
            rate = _number(f"{f}.sample_rate", rate, positive=True)
        if len(value) > 1 and (ch is None or rate is None):
            # fusion needs both (Trial objects carry them); a bare array is a single stream only
            raise _bad(f"{f}.sample_rate" if ch is not None else f"{f}.channels",
                       "is null, but a readout fusing several streams knows each stream's "
                       "channels and rate")
        out.append(StreamLayout(s["sensing"], tuple(ch) if ch is not None else None, rate, n))
    return tuple(out)


def _array(arrays: Mapping[str, Any], name: str, shape: tuple[int, ...], kind: str) -> np.ndarray:
    a = np.asarray(arrays[name])
    if kind == "b" and a.dtype != bool:
        raise S2LDataError(f"array '{name}' must be bool, got {a.dtype}")
    if kind == "f" and not np.issubdtype(a.dtype, np.floating):
        raise S2LDataError(f"array '{name}' must be floating point, got {a.dtype}")
    if a.shape != shape:
        raise S2LDataError(f"array '{name}' has shape {a.shape}, the metadata gives {shape}")
    if kind == "f" and not np.isfinite(a).all():
        raise S2LDataError(f"array '{name}' holds non-finite values (NaN/inf)")
    return a


def check_state(arrays: Mapping[str, Any], meta: Mapping[str, Any]) -> None:
    """Check a readout's state field by field.

    Args:
        arrays: the state's arrays, :data:`ARRAYS`.
        meta: the state's metadata, :data:`FIELDS` (other keys are ignored).

    Raises:
        S2LDataError: the first field that is missing, of the wrong type, out of range or
            inconsistent with another field or an array; the message names it.
    """
    if not isinstance(meta, Mapping) or not isinstance(arrays, Mapping):
        raise S2LDataError(f"a state's metadata and arrays are mappings, got {type(meta).__name__} "
                           f"and {type(arrays).__name__}")
    for f in FIELDS:
        if f not in meta:
            raise _bad(f, "is missing")
    for name in ARRAYS:
        if name not in arrays:
            raise S2LDataError(f"array '{name}' is missing")
    _text("library_version", meta["library_version"])
    created = _text("created_utc", meta["created_utc"])
    try:
        _dt.datetime.fromisoformat(created)
    except ValueError:
        raise _bad("created_utc", f"must be an ISO 8601 time, got {created!r}") from None
    rep = meta["representation"]
    if rep not in REPRESENTATIONS:
        raise _bad("representation", f"must be one of {list(REPRESENTATIONS)}, got {rep!r}")
    _number("ridge", meta["ridge"])
    for f in ("early", "late"):
        if not _is_number(meta[f]) or not 0 < meta[f] <= 1:
            raise _bad(f, f"must be a fraction in (0, 1], got {meta[f]!r}")
    if meta["window"] is not None:
        w = _mapping("window", meta["window"], ("window_s", "delay_s"))
        _number("window.window_s", w["window_s"], positive=True)
        _number("window.delay_s", w["delay_s"])      # the window starts after SHAKE_END

    layout = _streams(meta["streams"])
    if meta["channels"] != layout_channels(layout):
        raise _bad("channels", f"{meta['channels']!r} is not the streams' channels "
                               f"{layout_channels(layout)!r}")
    if meta["sample_rate"] != layout_sample_rate(layout):
        raise _bad("sample_rate", f"{meta['sample_rate']!r} is not the streams' rate "
                                  f"{layout_sample_rate(layout)!r}")
    n_frames = meta["n_frames"]
    if n_frames is not None:
        if not isinstance(n_frames, list) or len(n_frames) != len(layout):
            raise _bad("n_frames", f"must be a list of one frame count per stream ({len(layout)}), "
                                   f"got {n_frames!r}")
        for i, n in enumerate(n_frames):
            _int(f"n_frames[{i}]", n, 1)
            if rep == "summary":
                try:
                    segment_lengths(n, meta["early"], meta["late"])
                except S2LDataError as exc:
                    raise _bad(f"n_frames[{i}]", str(exc)) from None

    d = _int("n_features", meta["n_features"], 1)
    per_stream = N_SUMMARY if rep == "summary" else 1
    channels = [s.n_channels for s in layout]
    if sum(channels) * per_stream != d:
        raise _bad("n_features", f"is {d}, but {rep} features of streams with {channels} channels "
                                 f"are {sum(channels) * per_stream}")
    if meta["feature_names"] != feature_names(layout, rep):
        raise _bad("feature_names", f"is not the list of {rep} feature names of the streams' "
                                    "channels")
    k = _int("n_outputs", meta["n_outputs"], 1)

    train = _mapping("train", meta["train"], ("n_trials", "trial_ids", "data_sha256", "hash_recipe"))
    n_trials = _int("train.n_trials", train["n_trials"], 2)   # fit() needs 2
    ids = train["trial_ids"]
    if not isinstance(ids, list) or not all(isinstance(t, str) for t in ids) or len(ids) != n_trials:
        raise _bad("train.trial_ids", f"must be a list of {n_trials} trial ids (train.n_trials)")
    sha = train["data_sha256"]
    if not isinstance(sha, str) or not _SHA256.fullmatch(sha):
        raise _bad("train.data_sha256", f"must be 64 lowercase hex digits, got {sha!r}")
    _text("train.hash_recipe", train["hash_recipe"])

    targets = meta["targets"]
    n_targets = 0
    if targets is not None:
        targets = _mapping("targets", targets, ("name", "labels"))
        if not isinstance(targets["name"], str):
            raise _bad("targets.name", f"must be a string, got {targets['name']!r}")
        labels = _strings("targets.labels", targets["labels"])
        if not labels:
            raise _bad("targets.labels", "is empty; a target scheme defines at least one label")
        n_targets = len(labels)

    # Counts the metadata states and the arrays have: a mismatch names both.
    for field, n, name, axis, what in (("n_outputs", k, "coef", 1, "outputs"),
                                       ("train.n_trials", n_trials, "train_targets", 0, "rows"),
                                       ("targets.labels" if targets is not None else "targets",
                                        n_targets, "target_vectors", 0, "rows")):
        a = np.asarray(arrays[name])
        if a.ndim == 2 and a.shape[axis] != n:
            raise _bad(field, f"gives {n}, but array '{name}' has {a.shape[axis]} {what}")
    coef = _array(arrays, "coef", (1 + d, k), "f")
    _array(arrays, "mean", (d,), "f")
    scale = _array(arrays, "scale", (d,), "f")
    active = _array(arrays, "active", (d,), "b")
    _array(arrays, "train_targets", (n_trials, k), "f")
    vectors = _array(arrays, "target_vectors", (n_targets, k), "f")
    if (scale <= 0).any():
        raise S2LDataError("array 'scale' must be > 0 (the training std, 1 for constant features)")
    if (scale[~active] != 1).any() or (coef[1:][~active] != 0).any():
        # the constant-feature rule: such a feature has scale 1 and weight exactly 0
        raise S2LDataError("arrays 'scale' / 'coef' break the constant-feature rule (an inactive "
                           "feature has scale 1 and weight 0)")
    if n_targets and len(np.unique(vectors, axis=0)) != n_targets:
        raise S2LDataError("array 'target_vectors' gives two labels the same target vector")
    _calibration(arrays, meta.get("calibration"), sum(channels) * N_SUMMARY, k)
    _moments(arrays, meta.get("moments"), rep, d, k)
    _lineage(meta.get("lineage"), train["hash_recipe"])


def _moments(arrays: Mapping[str, Any], moments: Any, rep: str, d: int, k: int) -> None:
    """The optional training statistics: metadata ``moments`` and the MOMENTS_ARRAYS together."""
    present = [n for n in MOMENTS_ARRAYS if n in arrays]
    if moments is None:
        if present:
            raise _bad("moments", f"is null, but the moments arrays {present} are there")
        return
    moments = _mapping("moments", moments, ("rows",))
    rows = "trials" if rep == "summary" else "frames"
    if moments["rows"] != rows:
        raise _bad("moments.rows", f"must be {rows!r} for a {rep} readout, got {moments['rows']!r}")
    missing = [m for m in MOMENTS_ARRAYS if m not in arrays]
    if missing:
        raise S2LDataError(f"array '{missing[0]}' is missing (the readout says it has its training statistics)")
    weight = _array(arrays, "moments_weight", (1,), "f")
    if not weight[0] > 0:
        raise S2LDataError("array 'moments_weight' must be > 0 (the training rows' total weight)")
    _array(arrays, "moments_mean", (d,), "f")
    scatter = _array(arrays, "moments_scatter", (d, d), "f")
    if (np.diag(scatter) < -1e-9 * max(1.0, float(np.abs(scatter).max()))).any():
        raise S2LDataError("array 'moments_scatter' must have a non-negative diagonal (a scatter matrix)")
    if (_array(arrays, "moments_maxabs", (d,), "f") < 0).any():
        raise S2LDataError("array 'moments_maxabs' must be >= 0 (largest absolute values)")
    _array(arrays, "moments_ymean", (k,), "f")
    _array(arrays, "moments_cross", (d, k), "f")


def _lineage(lineage: Any, recipe: str) -> None:
    """The optional update history: a list of records, one per update (Readout.update)."""
    if lineage is None:
        lineage = []
    if not isinstance(lineage, list):
        raise _bad("lineage", f"must be a list of update records, got {type(lineage).__name__}")
    for i, u in enumerate(lineage):
        u = _mapping(f"lineage[{i}]", u, ("parent_model_sha256", "parent_train_data_sha256", "parent_n_trials",
                                            "added_trial_ids", "added_data_sha256", "forgetting", "created_utc"))
        if u["parent_model_sha256"] is not None and not (isinstance(u["parent_model_sha256"], str)
                                                         and _SHA256.fullmatch(u["parent_model_sha256"])):
            raise _bad(f"lineage[{i}].parent_model_sha256", "must be 64 lowercase hex digits or null")
        for f in ("parent_train_data_sha256", "added_data_sha256"):
            if not isinstance(u[f], str) or not _SHA256.fullmatch(u[f]):
                raise _bad(f"lineage[{i}].{f}", f"must be 64 lowercase hex digits, got {u[f]!r}")
        _int(f"lineage[{i}].parent_n_trials", u["parent_n_trials"], 2)
        if not _strings(f"lineage[{i}].added_trial_ids", u["added_trial_ids"]):
            raise _bad(f"lineage[{i}].added_trial_ids", "is empty; an update adds at least one trial")
        if not _is_number(u["forgetting"]) or not 0 < u["forgetting"] <= 1:
            raise _bad(f"lineage[{i}].forgetting", f"must be in (0, 1], got {u['forgetting']!r}")
        _text(f"lineage[{i}].created_utc", u["created_utc"])
    if lineage and recipe != "s2l-update-sha256-v1":
        raise _bad("train.hash_recipe", f"must be 's2l-update-sha256-v1' for an updated readout, got {recipe!r}")


def _calibration(arrays: Mapping[str, Any], cal: Any, d_summary: int, k: int) -> None:
    """The optional calibration: metadata ``calibration`` and the CALIBRATION_ARRAYS together."""
    present = [n for n in CALIBRATION_ARRAYS if n in arrays]
    if cal is None:
        if present:
            raise _bad("calibration", f"is null, but the calibration arrays {present} are there")
        return
    cal = _mapping("calibration", cal, ("level", "false_alarm", "protocol", "n_scores"))
    for f in ("level", "false_alarm"):
        if not _is_number(cal[f]) or not 0 < cal[f] < 1:
            raise _bad(f"calibration.{f}", f"must be a number in (0, 1), got {cal[f]!r}")
    _text("calibration.protocol", cal["protocol"])
    n = _int("calibration.n_scores", cal["n_scores"], 1)
    missing = [m for m in CALIBRATION_ARRAYS if m not in arrays]
    if missing:
        raise S2LDataError(f"array '{missing[0]}' is missing (the readout says it is calibrated)")
    scores = _array(arrays, "conformal_scores", (n,), "f")
    if (scores < 0).any() or (np.diff(scores) < 0).any():
        raise S2LDataError("array 'conformal_scores' must be distances (>= 0), sorted ascending")
    _array(arrays, "novelty_mean", (d_summary,), "f")
    scale = _array(arrays, "novelty_scale", (d_summary,), "f")
    active = _array(arrays, "novelty_active", (d_summary,), "b")
    if (scale <= 0).any():
        raise S2LDataError("array 'novelty_scale' must be > 0 (the training std, 1 for constant features)")
    a = int(active.sum())
    _array(arrays, "novelty_location", (a,), "f")
    _array(arrays, "novelty_loadings", (k, a), "f")
    _array(arrays, "novelty_precision", (a, a), "f")
    held = np.asarray(arrays["novelty_held_out"])
    if held.ndim != 1 or held.size < 3:
        raise S2LDataError(f"array 'novelty_held_out' must hold >= 3 scores, has shape {held.shape}")
    held = _array(arrays, "novelty_held_out", held.shape, "f")
    if (held < 0).any() or (np.diff(held) < 0).any():
        raise S2LDataError("array 'novelty_held_out' must be scores (>= 0), sorted ascending")


__all__ = ["FIELDS", "check_state"]

"""Versioned, non-executable model file for a fitted :class:`Readout`.

Format ``s2l-readout`` version 1: a NumPy ``.npz`` archive (a zip of ``.npy`` arrays; it is read
with ``allow_pickle=False``, so loading never executes code) with these members:

==================  =============  ==========================================================
``coef``            (1+D, k) f8    row 0 = bias, rows 1.. = weights on z-scored features
``mean``            (D,) f8        training feature means
``scale``           (D,) f8        training std (1 for constant features)
``active``          (D,) bool      False for constant features (weight exactly 0)
``train_targets``   (N, k) f8      training target vectors, trial order
``target_vectors``  (K, k) f8      the scheme's target vectors (K = 0 without a scheme)
``metadata``        (L,) u1        UTF-8 JSON document, see docs/readout.md
==================  =============  ==========================================================

The JSON carries format name/version, library version, creation time (UTC), representation,
ridge, early/late fractions, window, stream layout (sensing, channel names, sample rate),
frame counts, feature names, target scheme labels, training trial ids, the training-data hash
(recipe ``s2l-train-sha256-v1``) and a SHA-256 of every array so that corruption or an edited
array is detected. Files are written atomically (temporary file + rename).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Dict, Union

import numpy as np

from ._version import MODEL_FORMAT_NAME, MODEL_FORMAT_VERSION, __version__
from .errors import ModelFileError, ModelVersionError, NotFittedError
from .features import StreamLayout
from .targets import TargetScheme
from .trials import WindowSpec

ARRAYS = ("coef", "mean", "scale", "active", "train_targets", "target_vectors")


def _array_digest(a: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(f"{a.dtype.str}|{a.shape}|".encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def save_readout(ro: Any, path: Union[str, Path]) -> Path:
    if not ro.is_fitted:
        raise NotFittedError("cannot save an unfitted Readout; call fit() first")
    p = ro.params
    k = p.coef.shape[1]
    arrays: Dict[str, np.ndarray] = {
        "coef": np.asarray(p.coef, dtype="<f8"),
        "mean": np.asarray(p.mean, dtype="<f8"),
        "scale": np.asarray(p.scale, dtype="<f8"),
        "active": np.asarray(p.active, dtype=bool),
        "train_targets": np.asarray(ro.train_targets, dtype="<f8"),
        "target_vectors": (np.asarray(ro.scheme.vectors, dtype="<f8") if ro.scheme is not None
                           else np.zeros((0, k), dtype="<f8")),
    }
    meta = {
        "format": MODEL_FORMAT_NAME,
        "format_version": MODEL_FORMAT_VERSION,
        "library_version": ro.library_version,
        "saved_by_library_version": __version__,
        "created_utc": ro.created_utc,
        "representation": ro.representation,
        "ridge": ro.ridge,
        "early": ro.early,
        "late": ro.late,
        "window": ro.window.to_dict() if ro.window is not None else None,
        "streams": [s.to_dict() for s in ro.layout],
        "channels": ro.channels,
        "sample_rate": ro.sample_rate,
        "n_frames": list(ro.n_frames) if ro.n_frames is not None else None,
        "n_features": int(p.mean.size),
        "n_outputs": int(k),
        "feature_names": ro.feature_names,
        "targets": ({"name": ro.scheme.name, "labels": list(ro.scheme.labels)} if ro.scheme is not None else None),
        "train": {
            "n_trials": int(ro.train_targets.shape[0]),
            "trial_ids": list(ro.train_trial_ids),
            "data_sha256": ro.train_data_sha256,
            "hash_recipe": "s2l-train-sha256-v1",
        },
        "arrays_sha256": {name: _array_digest(a) for name, a in arrays.items()},
    }
    blob = json.dumps(meta, indent=1, sort_keys=True, allow_nan=False).encode("utf-8")
    arrays["metadata"] = np.frombuffer(blob, dtype=np.uint8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=str(path.parent))
    try:
        with os.fdopen(fd, "wb") as fh:  # a file object: numpy does not append ".npz"
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def read_model_file(path: Union[str, Path]) -> tuple:
    """Read and verify a model file -> (arrays, metadata). Raises :class:`ModelFileError`."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"no model file at {path}; check the path or train and save a readout first")
    fix = "re-save it from the training run (s2l readout files are written by Readout.save)"
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ModelFileError(f"{path} is a single .npy array, not an s2l readout file; {fix}")
        with z:
            names = set(z.files)
            missing = sorted((set(ARRAYS) | {"metadata"}) - names)
            if missing:
                raise ModelFileError(f"{path} is not a complete s2l readout file (missing {missing}); {fix}")
            arrays = {n: z[n] for n in ARRAYS}
            raw_meta = z["metadata"]
    except ModelFileError:
        raise
    except Exception as exc:  # zipfile/numpy raise many types for damaged files; all mean "corrupt"
        raise ModelFileError(f"{path} is not a readable s2l readout file - corrupt, truncated or another "
                             f"format ({type(exc).__name__}: {exc}); {fix}") from None
    try:
        if raw_meta.dtype != np.uint8 or raw_meta.ndim != 1:
            raise ValueError("metadata member is not a byte string")
        meta = json.loads(raw_meta.tobytes().decode("utf-8"))
        if not isinstance(meta, dict):
            raise ValueError("metadata is not a JSON object")
    except (ValueError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"{path}: unreadable metadata ({exc}); {fix}") from None
    if meta.get("format") != MODEL_FORMAT_NAME:
        raise ModelFileError(f"{path}: format {meta.get('format')!r} is not {MODEL_FORMAT_NAME!r}; {fix}")
    ver = meta.get("format_version")
    if not isinstance(ver, int) or isinstance(ver, bool) or ver < 1:
        raise ModelVersionError(f"{path}: invalid format_version {ver!r}; {fix}")
    if ver > MODEL_FORMAT_VERSION:
        raise ModelVersionError(
            f"{path} uses model format version {ver} (written by s2l_inference "
            f"{meta.get('library_version', '?')}); this is s2l_inference {__version__}, which reads "
            f"format version <= {MODEL_FORMAT_VERSION}; upgrade s2l_inference to load it")
    digests = meta.get("arrays_sha256", {})
    for n in ARRAYS:
        if digests.get(n) != _array_digest(arrays[n]):
            raise ModelFileError(f"{path}: array '{n}' does not match its checksum - the file was "
                                 f"corrupted or edited; {fix}")
    return arrays, meta


def load_readout(path: Union[str, Path]) -> Any:
    from .readout import LinearParams, Readout

    arrays, meta = read_model_file(path)
    try:
        ro = Readout(meta["representation"], ridge=meta["ridge"], early=meta["early"], late=meta["late"])
        d, k = int(meta["n_features"]), int(meta["n_outputs"])
        coef, mean, scale, active = arrays["coef"], arrays["mean"], arrays["scale"], arrays["active"]
        if coef.shape != (1 + d, k) or mean.shape != (d,) or scale.shape != (d,) or active.shape != (d,):
            raise ValueError(f"array shapes {coef.shape}, {mean.shape}, {scale.shape}, {active.shape} "
                             f"do not fit {d} features x {k} outputs")
        if active.dtype != bool or not (np.isfinite(coef).all() and np.isfinite(mean).all()
                                        and np.isfinite(scale).all() and (scale > 0).all()):
            raise ValueError("non-finite weights/statistics or non-positive scale")
        layout = tuple(StreamLayout.from_dict(s) for s in meta["streams"])
        per_stream = 8 if meta["representation"] == "summary" else 1
        if sum(s.n_channels for s in layout) * per_stream != d:
            raise ValueError(f"stream layout ({[s.n_channels for s in layout]} channels) does not give {d} features")
        ro._params = LinearParams(mean.astype(np.float64), scale.astype(np.float64), active.copy(),
                                  coef.astype(np.float64))
        ro.layout = layout
        ro.n_frames = tuple(int(v) for v in meta["n_frames"]) if meta.get("n_frames") is not None else None
        ro.window = WindowSpec.from_dict(meta["window"]) if meta.get("window") else None
        tg = meta.get("targets")
        ro.scheme = (TargetScheme(tg["name"], tuple(tg["labels"]), arrays["target_vectors"].astype(np.float64))
                     if tg else None)
        ro.train_targets = arrays["train_targets"].astype(np.float64)
        tr = meta["train"]
        ro.train_trial_ids = [str(t) for t in tr["trial_ids"]]
        ro.train_data_sha256 = str(tr["data_sha256"])
        ro.created_utc = str(meta["created_utc"])
        ro.library_version = str(meta["library_version"])
        if ro.train_targets.shape != (int(tr["n_trials"]), k) or len(ro.train_trial_ids) != int(tr["n_trials"]):
            raise ValueError("training record (targets / trial ids) is inconsistent")
    except ModelFileError:
        raise
    except Exception as exc:  # any inconsistency in a file that passed the checksums
        raise ModelFileError(f"{path}: inconsistent model file ({type(exc).__name__}: {exc}); "
                             "re-save it from the training run") from None
    ro.metadata = meta
    return ro


__all__ = ["save_readout", "load_readout", "read_model_file"]

"""Versioned, non-executable model file for a fitted :class:`Readout`: bytes, checksums, versions.

What is stored is the readout's own state (:meth:`Readout.state` / :meth:`Readout.from_state`);
this module only turns it into a file and back, and refuses damaged, edited, foreign or newer
files. It imports nothing of the readout (``state_checks.py`` checks what the state says).

Format ``s2l-readout`` version 3: a NumPy ``.npz`` archive (a zip of ``.npy`` arrays; it is read
with ``allow_pickle=False``, so loading never executes code) with exactly these members:

==================  =============  ==========================================================
``coef``            (1+D, k) f8    row 0 = bias, rows 1.. = weights on z-scored features
``mean``            (D,) f8        training feature means
``scale``           (D,) f8        training std (1 for constant features)
``active``          (D,) bool      False for constant features (weight exactly 0)
``train_targets``   (N, k) f8      training target vectors, trial order
``target_vectors``  (K, k) f8      the scheme's target vectors (K = 0 without a scheme)
``metadata``        (L,) u1        UTF-8 JSON document, see docs/readout.md
==================  =============  ==========================================================

and, for a readout fitted by this library version (metadata ``moments`` not null; version 4), its
training rows' sufficient statistics (:data:`MOMENTS_ARRAYS`, core/moments.py: what an update adds
trials to)::

    moments_weight     (1,) f8      total row weight (trials for summary, frames for raw)
    moments_mean       (D,) f8      the rows' mean
    moments_scatter    (D, D) f8    their centred scatter
    moments_maxabs     (D,) f8      their largest |x| (the constant-feature rule)
    moments_ymean      (k,) f8      the rows' mean target
    moments_cross      (D, k) f8    the centred feature-target cross moments

and, for a readout calibrated at training time (metadata ``calibration`` not null; version 3),
all of these too (:data:`CALIBRATION_ARRAYS`; core/confidence.py and core/novelty.py)::

    conformal_scores   (n,) f8      held-out distance of ybar to the true target, sorted
    novelty_mean       (D,) f8      training mean of the summary features xi
    novelty_scale      (D,) f8      their std (1 for constant features)
    novelty_active     (D,) bool    False for constant features
    novelty_location   (A,) f8      intercept of the z-scored active features' trend on the target
    novelty_loadings   (k, A) f8    its slope per target component
    novelty_precision  (A, A) f8    inverse Ledoit-Wolf covariance of the trend's residuals
    novelty_held_out   (n,) f8      leave-one-out novelty scores of the training trials, sorted

The JSON carries format name/version, library version, creation time (UTC), representation,
ridge, early/late fractions, window, stream layout (sensing, channel names, sample rate),
frame counts, feature names, target scheme labels, training trial ids, the training-data hash
(recipe ``s2l-train-sha256-v1``), a SHA-256 of every array (``arrays_sha256``) and
``model_sha256``: the SHA-256 of the whole metadata document but itself (so of every field and,
through ``arrays_sha256``, of every array; :func:`model_digest`). Any edit - a reordered
channel list, another delay, a changed array - is refused as a checksum mismatch, and the
inference node's model id is derived from ``model_sha256``, so two different models never share
an id.

Version 4 adds the moments and the metadata ``lineage`` (one record per update: the parent's
model and data checksums, the added trial ids, the forgetting factor). Version 3 is version 4
without them; version 2 is version 3 without the calibration (never any of its members); version 1 (the same
members, no ``model_sha256``: only the arrays were checksummed) is still
read, with its own rule: the arrays are verified, and ``model_sha256`` is computed on reading so
the model id still changes with any edit of the metadata (which a version 1 file cannot detect).

Files are written atomically (temporary file in the same folder + rename) with the permissions
of any file the user creates, like the JSON report of ``s2l-train``: ``0666`` less the umask,
i.e. ``0644`` (``rw-r--r--``) under the usual umask 022 - a model is shared, not a secret.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ._version import MODEL_FORMAT_NAME, MODEL_FORMAT_VERSION, __version__
from .errors import ModelFileError, ModelVersionError

#: the arrays of a model file (a readout's state, :meth:`Readout.state`), beside ``metadata``
ARRAYS = ("coef", "mean", "scale", "active", "train_targets", "target_vectors")
#: the arrays of a calibrated readout (format version 3): all of them or none
CALIBRATION_ARRAYS = ("conformal_scores", "novelty_mean", "novelty_scale", "novelty_active",
                      "novelty_location", "novelty_loadings", "novelty_precision", "novelty_held_out")
#: the training rows' sufficient statistics (format version 4, core/moments.py): all or none
MOMENTS_ARRAYS = ("moments_weight", "moments_mean", "moments_scatter", "moments_maxabs", "moments_ymean",
                  "moments_cross")
#: the optional groups of members, each all or none: (members, the format version that added
#: them, what they are)
OPTIONAL_GROUPS = ((CALIBRATION_ARRAYS, 3, "calibration"), (MOMENTS_ARRAYS, 4, "moments"))


def members(names) -> tuple[str, ...] | None:
    """The array members of a state or file, in file order (None: not a model's).

    A model's are ARRAYS, optionally with every one of CALIBRATION_ARRAYS and of MOMENTS_ARRAYS.
    """
    names = set(names)
    out = ARRAYS
    rest = names - set(ARRAYS)
    if not set(ARRAYS) <= names:
        return None
    for group, _, _ in OPTIONAL_GROUPS:
        if set(group) <= rest:
            out += group
            rest -= set(group)
    return out if not rest else None


def _array_digest(a: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(f"{a.dtype.str}|{a.shape}|".encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def model_digest(meta: Mapping[str, Any]) -> str:
    """The model checksum ``model_sha256`` of a model file's metadata.

    Args:
        meta: the metadata as JSON values (with ``arrays_sha256``, so the arrays are covered too).

    Returns:
        The SHA-256 (hex) of the canonical JSON of every field but ``model_sha256`` itself: keys
        sorted, no whitespace, ASCII - the same for the writer's document and the reader's.
    """
    doc = {k: v for k, v in meta.items() if k != "model_sha256"}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(",", ":")).encode("ascii")).hexdigest()


def _open_new(path: Path) -> tuple[int, Path]:
    """A new temporary file beside ``path``, created ``0666`` less the umask.

    That is how any file the user creates gets its permissions (the report of ``s2l-train``
    too); ``tempfile.mkstemp`` would make it ``0600``, and the rename would keep that.

    Returns:
        ``(fd, path)`` of the open, empty file.

    Raises:
        FileExistsError: no free name after 100 random tries.
    """
    for _ in range(100):
        tmp = path.with_name(f"{path.name}.{os.urandom(4).hex()}.tmp")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary file name beside {path}")


def write_model_file(state: Mapping[str, Any], path: str | Path) -> Path:
    """Write a readout's state (:meth:`Readout.state`) as a model file, atomically.

    The state's metadata is stored as it is, plus the format name and version, the library
    version that saves it, a SHA-256 of every array and the model checksum over all of it
    (:func:`model_digest`). The file gets ``0666`` less the umask (``0644`` under umask 022).

    Args:
        state: ``{"arrays": {name: ndarray}, "metadata": {...}}`` with exactly the members
            :data:`ARRAYS` (plus all of :data:`CALIBRATION_ARRAYS` for a calibrated readout)
            and JSON-serialisable, finite metadata.
        path: the file to write (no suffix is added); its folder is created.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ValueError: the state's arrays are not the format's members, or the metadata is not
            strict JSON (NaN / inf).
    """
    arrays = dict(state["arrays"])
    names = members(arrays)
    if names is None:
        raise ValueError(f"a model file holds the arrays {list(ARRAYS)} (and, calibrated, all of "
                         f"{list(CALIBRATION_ARRAYS)}), the state has {sorted(arrays)}")
    meta = dict(state["metadata"])
    meta.update({
        "format": MODEL_FORMAT_NAME,
        "format_version": MODEL_FORMAT_VERSION,
        "saved_by_library_version": __version__,
        "arrays_sha256": {name: _array_digest(arrays[name]) for name in names},
    })
    # The checksum is taken over the document as a reader parses it (tuples are lists, ...).
    meta = json.loads(json.dumps(meta, allow_nan=False))
    meta["model_sha256"] = model_digest(meta)
    blob = json.dumps(meta, indent=1, sort_keys=True, allow_nan=False).encode("utf-8")
    arrays["metadata"] = np.frombuffer(blob, dtype=np.uint8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _open_new(path)
    try:
        with os.fdopen(fd, "wb") as fh:  # a file object: numpy does not append ".npz"
            np.savez(fh, **{name: arrays[name] for name in (*names, "metadata")})
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


#: how every zip archive starts (a local file header, or the end record of an empty one)
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC = b"\x93NUMPY"


def read_model_file(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a model file and verify its format, version and checksums.

    Args:
        path: a file written by :func:`write_model_file`.

    Returns:
        ``(arrays, metadata)``: the :data:`ARRAYS` members (and the :data:`CALIBRATION_ARRAYS`
        of a calibrated readout) and the whole JSON metadata, which
        :meth:`Readout.from_state` turns into a readout. ``metadata["model_sha256"]`` is the
        verified model checksum (format 2) or the one computed on reading (format 1).

    Raises:
        ModelFileError: missing, not a model file, corrupt, or an array or the metadata does not
            match its checksum.
        ModelVersionError: an invalid or newer format version.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"no model file at {path}; check the path or train and save a readout first")
    fix = "re-save it from the training run (s2l readout files are written by Readout.save)"
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(_NPY_MAGIC))
    except OSError as exc:
        raise ModelFileError(f"cannot read {path} ({exc.strerror}); check its permissions") from None
    if head.startswith(_NPY_MAGIC):
        raise ModelFileError(f"{path} is a single .npy array, not an s2l readout file; {fix}")
    if not head.startswith(_ZIP_MAGIC):
        # Checked here: numpy would try it as a pickle and say "pickled data".
        raise ModelFileError(f"{path} is not a model file (an s2l readout file is an .npz archive "
                             "written by Readout.save or s2l-train); check the path")
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            missing = sorted((set(ARRAYS) | {"metadata"}) - names)
            if missing:
                raise ModelFileError(f"{path} is not a complete s2l readout file (missing {missing}); {fix}")
            known = set(ARRAYS).union(*(g for g, _, _ in OPTIONAL_GROUPS), {"metadata"})
            extra = sorted(names - known)
            if extra:
                raise ModelFileError(f"{path} has members an s2l readout file does not have ({extra}); {fix}")
            present = []
            for group, since, what in OPTIONAL_GROUPS:
                have = sorted(names & set(group))
                if have and len(have) != len(group):
                    raise ModelFileError(f"{path} has only part of a readout's {what} ({have} of "
                                         f"{list(group)}); {fix}")
                if have:
                    present.append((group, since, what))
            arrays = {n: z[n] for n in ARRAYS + sum((g for g, _, _ in present), ())}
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
    for _, since, what in present:
        if ver < since:
            raise ModelFileError(f"{path}: format version {ver} has no {what} arrays, this file has; {fix}")
    digests = meta.get("arrays_sha256")
    digests = digests if isinstance(digests, dict) else {}
    for n in arrays:
        if digests.get(n) != _array_digest(arrays[n]):
            raise ModelFileError(f"{path}: array '{n}' does not match its checksum - the file was "
                                 f"corrupted or edited; {fix}")
    digest = model_digest(meta)
    if ver >= 2:
        if meta.get("model_sha256") != digest:
            raise ModelFileError(f"{path}: the metadata does not match its checksum (model_sha256) - "
                                 f"the file was corrupted or edited; {fix}")
    else:
        # Version 1 checksummed only the arrays: the digest cannot be verified, but a model id
        # derived from it still tells an edited file from the original.
        meta["model_sha256"] = digest
    return arrays, meta


__all__ = ["ARRAYS", "CALIBRATION_ARRAYS", "MOMENTS_ARRAYS", "OPTIONAL_GROUPS", "members", "model_digest",
           "write_model_file", "read_model_file"]

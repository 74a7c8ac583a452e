"""The model file format's checksum recipe (docs/readout.md), computed independently of
s2l_inference.core.model_file, for tests that edit model files and sign them again."""
from __future__ import annotations

import hashlib
import json

import numpy as np


def array_digest(a) -> str:
    """An array's checksum: SHA-256 over dtype, shape and bytes."""
    h = hashlib.sha256(f"{a.dtype.str}|{a.shape}|".encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def model_digest(meta: dict) -> str:
    """The model checksum: SHA-256 of the canonical JSON of every metadata field but itself."""
    doc = {k: v for k, v in meta.items() if k != "model_sha256"}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def members(path) -> tuple[dict, dict]:
    """A model file's arrays and its decoded metadata."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return arrays, json.loads(arrays.pop("metadata").tobytes())

"""Model files edited after saving, as a hand edit or a damaged writer would leave them."""
from __future__ import annotations

import json

import numpy as np

from model_checksums import members, model_digest


def edited_copy(src, dst, edit, resign: bool):
    """A copy of model file ``src`` at ``dst`` with ``edit(metadata)`` applied, arrays untouched.

    ``resign`` also recomputes the model checksum (docs/readout.md's recipe), as the writer of a
    deliberately different model would; without it the copy is a tampered file.
    """
    arrays, meta = members(src)
    edit(meta)
    if resign:
        meta["model_sha256"] = model_digest(meta)
    arrays["metadata"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    dst.parent.mkdir(parents=True, exist_ok=True)
    with open(dst, "wb") as fh:
        np.savez(fh, **arrays)
    return dst


def reverse_channels(meta) -> None:
    """Reverse a single-stream model's channel order in every field that lists it."""
    s = meta["streams"][0]
    s["channels"] = s["channels"][::-1]
    meta["channels"] = s["channels"]
    names = meta["feature_names"]
    per = len(names) // len(s["channels"])
    meta["feature_names"] = [n for c in range(len(s["channels"]))[::-1] for n in names[c * per:(c + 1) * per]]

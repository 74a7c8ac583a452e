"""Content digests for provenance: which bag (and which label or model file) a result came from."""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

_BLOCK = 1 << 20


def sha256_file(path: str | os.PathLike) -> str:
    """The SHA-256 (hex) of one file's content."""
    h = hashlib.sha256()
    with Path(path).open("rb") as f:
        for chunk in iter(lambda: f.read(_BLOCK), b""):
            h.update(chunk)
    return h.hexdigest()


def bag_digest(path: str | os.PathLike) -> tuple[str, int]:
    """The SHA-256 over a bag folder's files and their total size.

    Args:
        path: a bag folder (or a single file).

    Returns:
        ``(hex digest, bytes)``: every file's relative name and content, in sorted order, so a
        renamed or changed file changes the digest.
    """
    p = Path(path)
    files = sorted(f for f in (p.rglob("*") if p.is_dir() else [p]) if f.is_file())
    h = hashlib.sha256()
    size = 0
    for f in files:
        h.update(str(f.relative_to(p) if p.is_dir() else f.name).encode() + b"\0")
        with f.open("rb") as fh:
            for chunk in iter(lambda: fh.read(_BLOCK), b""):
                h.update(chunk)
                size += len(chunk)
    return h.hexdigest(), size


__all__ = ["sha256_file", "bag_digest"]

"""The file names of updated readouts (``s2l-train --update``, inference_node ``online_update``)."""
from __future__ import annotations

import re
from pathlib import Path

_UPDATE_SUFFIX = re.compile(r"\.update\d+(-\d+)?$")


def update_base(path: Path) -> str:
    """The name a readout's updates are numbered under: the file stem without ``.update<N>``.

    Args:
        path: a model file, e.g. ``task1.npz``, ``task1.update2.npz`` or ``task1.update2-3.npz``
            (a name :func:`s2l_common.paths.free_path` made unique).

    Returns:
        ``task1`` for each of those.
    """
    return _UPDATE_SUFFIX.sub("", Path(path).stem)


def update_path(parent: Path, generation: int) -> Path:
    """``<base>.update<generation>.npz`` beside ``parent`` (not yet made unique)."""
    return Path(parent).with_name(f"{update_base(parent)}.update{int(generation)}.npz")


__all__ = ["update_base", "update_path"]

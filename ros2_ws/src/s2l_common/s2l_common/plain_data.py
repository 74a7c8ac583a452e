"""Results and parameters as plain Python data, for YAML and JSON files (reports, sim_params.yaml)."""
from __future__ import annotations

import math
from typing import Any

import numpy as np


def plain(x: Any) -> Any:
    """``x`` with numpy scalars and arrays turned into Python numbers and lists (recursively).

    Args:
        x: nested dicts, lists and tuples of anything.

    Returns:
        The same structure (tuples become lists) that ``yaml.safe_dump`` accepts.
    """
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return plain(x.tolist())
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


def jsonable(x: Any) -> Any:
    """``x`` as :func:`plain`, and valid JSON: string keys, NaN and infinities as None (null).

    Args:
        x: nested dicts, lists and tuples of anything.

    Returns:
        Data ``json.dumps`` writes without NaN/Infinity tokens.
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in plain(x)]
    x = plain(x)
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    return x


__all__ = ["plain", "jsonable"]

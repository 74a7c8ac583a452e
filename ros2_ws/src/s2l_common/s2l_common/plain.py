"""Plain Python data from results that hold numpy values, for the YAML and JSON files we write.

`plain` turns numpy scalars and arrays (at any depth of dicts, lists and tuples) into Python
numbers, booleans and lists, which ``yaml.safe_dump`` writes as plain values (a dataset's
``sim_params.yaml``, ``s2l-sim params``). `jsonable` does the same and also makes the result
strict JSON: NaN and inf become ``None`` and dict keys strings (``s2l-paper``'s results.json,
``s2l-train``'s report).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np


def plain(x: Any) -> Any:
    """``x`` with numpy scalars and arrays replaced by Python values (dicts keep their keys).

    Args:
        x: a number, array, dict, list or tuple (nested), or any other value, kept as it is.

    Returns:
        The same structure of Python values; tuples become lists.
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
    """``x`` as strict JSON values: :func:`plain`, with NaN / inf as ``None`` and string keys.

    Args:
        x: a number, array, dict, list or tuple (nested), or any other value, kept as it is.

    Returns:
        A structure that ``json.dumps(..., allow_nan=False)`` accepts when its leaves are
        numbers, strings, booleans or ``None``.
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, (np.integer, np.bool_)):
        return x.item()
    return x


__all__ = ["plain", "jsonable"]

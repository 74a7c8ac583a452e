"""Plain Python data from results that hold numpy values, for the YAML and JSON files we write.

`plain` turns numpy scalars and arrays (at any depth of dicts, lists and tuples) into Python
numbers, booleans and lists, which ``yaml.safe_dump`` writes as plain values (a dataset's
``sim_params.yaml``, ``s2l-sim params``). `jsonable` does the same and also makes the result
strict JSON: NaN and inf become ``None`` and dict keys strings (``s2l-paper``'s results.json,
``s2l-train``'s report). `message_plain` does it for a ROS message (rclpy's or rosbags'): its
fields as a dict, nested messages and arrays included; `flow_yaml` writes such data on one line
in YAML flow style, the way ``ros2 topic echo`` and ``ros2 action send_goal`` spell messages.
"""
from __future__ import annotations

import array
import dataclasses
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


def message_plain(msg: Any) -> Any:
    """The fields of a ROS message as plain Python data.

    Args:
        msg: an rclpy message (``get_fields_and_field_types``) or a rosbags message (a
            dataclass), or a value inside one.

    Returns:
        A dict of field name -> value for a message (in the message's field order), with nested
        messages as dicts and sequences (lists, ``array.array``, numpy arrays, bytes) as lists.
    """
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: message_plain(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if dataclasses.is_dataclass(msg) and not isinstance(msg, type):
        # rosbags' message classes carry their type name as a field, __msgtype__: not a ROS field
        return {f.name: message_plain(getattr(msg, f.name)) for f in dataclasses.fields(msg)
                if not f.name.startswith("__")}
    if isinstance(msg, (list, tuple, array.array, np.ndarray, bytes, bytearray)):
        return [message_plain(v) for v in msg]
    return plain(msg)


def flow_yaml(data: Any) -> str:
    """Plain data as one line of YAML in flow style, e.g. ``{container: bar, count: 2}``.

    Args:
        data: plain Python data (:func:`plain`, :func:`message_plain`); NaN is written ``.nan``.

    Returns:
        The text, without a trailing newline; ``yaml.safe_load`` reads it back.
    """
    import yaml

    return yaml.safe_dump(data, default_flow_style=True, width=float("inf"), sort_keys=False).strip()


__all__ = ["plain", "jsonable", "message_plain", "flow_yaml"]

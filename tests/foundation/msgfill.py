"""Fill any generated ROS message with deterministic non-default values (for round-trip tests).

rosidl_runtime_py (which has a similar helper) is not on PyPI, so this walks the generated
classes' own `get_fields_and_field_types()` description.
"""
from __future__ import annotations

import importlib
import random

_INTS = {"int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "byte", "octet", "char"}
_FLOATS = {"float", "double", "float32", "float64"}


def _scalar(type_name: str, rng: random.Random):
    if type_name == "boolean":
        return True
    if type_name in _INTS:
        return rng.randint(1, 100)
    if type_name in _FLOATS:
        return rng.randint(1, 1000) / 8.0  # exactly representable in float32
    if type_name in ("string", "wstring") or type_name.startswith(("string<", "wstring<")):
        return f"v{rng.randint(0, 999)}"
    return None


def _message_class(type_name: str):
    pkg, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def fill_message(msg, seed: int = 0):
    rng = random.Random(seed)
    for field, type_name in msg.get_fields_and_field_types().items():
        base = type_name
        is_seq = False
        if base.startswith("sequence<"):
            is_seq = True
            base = base[len("sequence<"):-1].split(",")[0]
        elif base.endswith("]"):
            # fixed-size arrays are left at their defaults: their size is part of the type
            continue
        value = _scalar(base, rng)
        if value is None:
            cls = _message_class(base)
            if is_seq:
                items = [cls() for _ in range(2)]
                for item in items:
                    fill_message(item, rng.randint(0, 10**6))
                setattr(msg, field, items)
            else:
                sub = cls()
                fill_message(sub, rng.randint(0, 10**6))
                setattr(msg, field, sub)
        else:
            setattr(msg, field, [value, _scalar(base, rng)] if is_seq else value)
    return msg

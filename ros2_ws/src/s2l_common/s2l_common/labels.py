"""The position labels of the s2l contract (TrialEvent.label, SimTruth.label, ComEstimate.label).

"coor1".."coor4" on the cross, the signed cell offset "-4".."+4" on the bar, and how label
values are compared and parsed.

Plain Python (no interfaces, no ROS), so the readout core (``s2l_inference.core``) builds its
target schemes on it and stays importable on its own; a test checks the sets against
TrialEvent.msg.
"""
from __future__ import annotations

import re
from typing import Any

import numpy as np

#: Cross labels: the four payload coordinates (TrialEvent.msg, label).
CROSS_LABELS = ("coor1", "coor2", "coor3", "coor4")
#: The bar's signed cell offsets o of the payload from the grasp point.
BAR_OFFSETS = tuple(range(-4, 5))

_INT_LABEL = re.compile(r"^[+-]?\d+$")


def bar_label(offset: Any) -> str:
    """The label of bar offset ``o``: "-4".."-1", "0", "+1".."+4".

    Args:
        offset: an integer offset in cells (or anything ``int()`` accepts, e.g. ``3.0``).

    Returns:
        The signed label; 0 has no sign.
    """
    o = int(offset)
    return f"{o:+d}" if o != 0 else "0"


#: Bar labels, in offset order.
BAR_LABELS = tuple(bar_label(o) for o in BAR_OFFSETS)


def label_key(label: Any) -> str:
    """The canonical text of a label, for comparing labels written differently.

    Args:
        label: a label as a string ("+3", "3", " -2", "coor1") or an integer offset.

    Returns:
        Integer offsets in bar form ("+3" for 3, "3" and "+3"; "0" for 0), other labels as
        their stripped text.
    """
    if isinstance(label, (int, np.integer)) and not isinstance(label, bool):
        return bar_label(int(label))
    s = str(label).strip()
    return bar_label(int(s)) if _INT_LABEL.match(s) else s


def label_value(value: Any) -> Any:
    """A label as the readout core's target schemes resolve it.

    Args:
        value: a label as it comes from a message, a label file or the command line.

    Returns:
        "+3" stays the string "+3"; an unsigned or negative integer text ("3", "-3") becomes
        the int offset; everything else is returned unchanged (stripped if a string).
    """
    if isinstance(value, str):
        s = value.strip()
        return int(s) if _INT_LABEL.match(s) and not s.startswith("+") else s
    return value


__all__ = ["CROSS_LABELS", "BAR_OFFSETS", "BAR_LABELS", "bar_label", "label_key", "label_value"]

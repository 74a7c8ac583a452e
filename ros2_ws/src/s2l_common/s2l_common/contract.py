"""Facts of the s2l message contract that code needs as values, each with one home.

- TrialEvent kinds, taken from the generated message class (``s2l_msgs/msg/TrialEvent.msg``);
- stamps: ``builtin_interfaces/Time`` <-> integer nanoseconds, and the tolerance within which two
  stamps of one clock count as the same instant.

The position labels (TrialEvent.label, SimTruth.label) are in ``s2l_common.labels``: plain
Python, so that the readout core uses them without the interfaces. Importing this module loads the
generated ``s2l_msgs.msg`` Python code (no rclpy); a test checks every value here against the
.msg files.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from s2l_msgs.msg import TrialEvent as _TrialEvent

# ------------------------------------------------------------------------------ trial events

#: TrialEvent kind names in the order of their values.
TRIAL_EVENT_NAMES = ("SHAKE_START", "SHAKE_END", "WINDOW_END", "ABORTED")
#: kind name -> value, from the generated class (the .msg constants), never retyped.
TRIAL_EVENT_KINDS: Mapping[str, int] = {n: int(getattr(_TrialEvent, n)) for n in TRIAL_EVENT_NAMES}
SHAKE_START = TRIAL_EVENT_KINDS["SHAKE_START"]
SHAKE_END = TRIAL_EVENT_KINDS["SHAKE_END"]
WINDOW_END = TRIAL_EVENT_KINDS["WINDOW_END"]
ABORTED = TRIAL_EVENT_KINDS["ABORTED"]


def trial_event_name(kind: int) -> str:
    """The name of a TrialEvent kind value, e.g. 1 -> "SHAKE_END".

    Args:
        kind: a ``TrialEvent.kind`` value.

    Returns:
        The constant's name, or ``"kind<N>"`` for a value the message does not define (a newer
        publisher), so that such an event is kept apart instead of being mistaken for another.
    """
    for name, value in TRIAL_EVENT_KINDS.items():
        if value == int(kind):
            return name
    return f"kind{int(kind)}"


def reshake_trial_id(first_id: str, shake: int) -> str:
    """The trial id of one shake of a grasp: the sequencer's re-shake (each shake is a trial).

    Args:
        first_id: the trial id of the grasp's first shake.
        shake: 0 for the first shake, 1, 2, ... for the re-shakes.

    Returns:
        ``first_id`` for shake 0, else ``<first_id>-s<shake + 1>`` (e.g. ``...-0003-s2``).

    Raises:
        ValueError: a negative shake.
    """
    if int(shake) < 0:
        raise ValueError(f"shake must be >= 0, got {shake}")
    return first_id if int(shake) == 0 else f"{first_id}-s{int(shake) + 1}"


# ------------------------------------------------------------------------------ stamps

NS_PER_S = 1_000_000_000
#: Stamps on one clock can disagree by rounding (integer ns arithmetic, a driver's float
#: stamps): a sample stamped this little before an instant still counts as "at" it.
STAMP_TOLERANCE_NS = 1_000


def stamp_to_ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` (or a ``std_msgs/Header``) as integer nanoseconds.

    Args:
        stamp: anything with ``sec`` and ``nanosec`` (rclpy or rosbags messages alike), or a
            header whose ``stamp`` has them.

    Returns:
        ``sec * 1e9 + nanosec`` as an exact integer.
    """
    t = getattr(stamp, "stamp", stamp)
    return int(t.sec) * NS_PER_S + int(t.nanosec)


def ns_to_sec_nanosec(ns: int) -> tuple[int, int]:
    """Integer nanoseconds as the ``(sec, nanosec)`` pair of a ``builtin_interfaces/Time``.

    Args:
        ns: nanoseconds (negative values give a negative ``sec`` and ``0 <= nanosec < 1e9``,
            as ROS defines it).

    Returns:
        ``(sec, nanosec)``.
    """
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return sec, nanosec


def set_stamp(stamp: Any, ns: int) -> None:
    """Write integer nanoseconds into a ``builtin_interfaces/Time`` in place.

    Args:
        stamp: a Time message (``sec``, ``nanosec`` attributes).
        ns: the time in nanoseconds.
    """
    stamp.sec, stamp.nanosec = ns_to_sec_nanosec(ns)


__all__ = [
    "TRIAL_EVENT_NAMES", "TRIAL_EVENT_KINDS", "SHAKE_START", "SHAKE_END", "WINDOW_END", "ABORTED",
    "trial_event_name", "reshake_trial_id", "NS_PER_S", "STAMP_TOLERANCE_NS", "stamp_to_ns", "ns_to_sec_nanosec",
    "set_stamp",
]

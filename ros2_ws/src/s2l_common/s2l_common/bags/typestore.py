"""The one typestore every bag of the project is written and read with.

ROS 2 Jazzy (rosbags' built-in store) plus the s2l_msgs messages parsed from their .msg files, and
the messages of the s2l_msgs actions parsed from their .action files:
``s2l_msgs/action/<Action>_Goal``, ``_Result``, ``_Feedback`` and ``_FeedbackMessage`` (the goal id
and the feedback: what the action's ``_action/feedback`` topic carries; its ``_action/status``
topic carries ``action_msgs/msg/GoalStatusArray``, which Jazzy's store has).

The .msg files are found in the installed share directory (ament index
``get_package_share_directory('s2l_msgs')/msg``) when that works, else in the source tree
(``ros2_ws/src/s2l_msgs/msg`` above this package); ``S2L_MSGS_DIR`` overrides both. The .action
files are in the ``action`` folder beside it.
"""
from __future__ import annotations

import os
import re
from functools import cache
from pathlib import Path
from typing import Any

from ..contract import ns_to_sec_nanosec


def msg_dir() -> Path:
    """The folder holding the s2l_msgs .msg files.

    Returns:
        ``$S2L_MSGS_DIR`` if set, else the installed share directory, else the source tree's.

    Raises:
        FileNotFoundError: none of them exists (the message names what was tried).
    """
    env = os.environ.get("S2L_MSGS_DIR")
    if env:
        p = Path(env)
        if not p.is_dir():
            raise FileNotFoundError(f"S2L_MSGS_DIR={env} is not a directory")
        return p
    try:  # lazily: ament_index_python may be missing outside a ROS environment
        from ament_index_python.packages import get_package_share_directory

        p = Path(get_package_share_directory("s2l_msgs")) / "msg"
        if p.is_dir():
            return p
    except Exception:
        pass
    here = Path(__file__).resolve()
    for parent in here.parents:
        for cand in (parent / "s2l_msgs" / "msg", parent / "src" / "s2l_msgs" / "msg",
                     parent / "ros2_ws" / "src" / "s2l_msgs" / "msg"):
            if cand.is_dir():
                return cand
    raise FileNotFoundError(
        "cannot find the s2l_msgs .msg files: neither an installed s2l_msgs (ament index) nor "
        "ros2_ws/src/s2l_msgs/msg above " + str(here) + "; set S2L_MSGS_DIR")


#: The parts of an action, in the order of the .action file's sections.
ACTION_PARTS = ("Goal", "Result", "Feedback")


def action_sections(text: str, where: str = "action") -> dict[str, str]:
    """The goal, result and feedback sections of an .action file.

    Args:
        text: the file's text.
        where: what to name in an error (the file).

    Returns:
        ``{"Goal": text, "Result": text, "Feedback": text}``, each as written (comments kept).

    Raises:
        ValueError: the text does not have exactly three sections separated by ``---`` lines.
    """
    parts = re.split(r"(?m)^---[ \t]*\n", text if text.endswith("\n") else text + "\n")
    if len(parts) != 3:
        raise ValueError(f"{where}: an .action file has 3 sections separated by '---' lines, found {len(parts)}")
    return dict(zip(ACTION_PARTS, parts))


def feedback_message_text(action_type: str) -> str:
    r"""The fields of an action's FeedbackMessage (as rosidl generates it), as .msg text.

    Args:
        action_type: e.g. ``"s2l_msgs/action/Regrasp"``.

    Returns:
        ``"unique_identifier_msgs/UUID goal_id\n<action_type>_Feedback feedback\n"``.
    """
    return f"unique_identifier_msgs/UUID goal_id\n{action_type}_Feedback feedback\n"


def action_dir() -> Path:
    """The folder holding the s2l_msgs .action files (beside :func:`msg_dir`)."""
    return msg_dir().parent / "action"


def _action_types(folder: Path) -> dict:
    from rosbags.typesys import get_types_from_msg

    types: dict = {}
    for f in sorted(folder.glob("*.action")):
        action_type = f"s2l_msgs/action/{f.stem}"
        for part, text in action_sections(f.read_text(), str(f)).items():
            types.update(get_types_from_msg(text, f"{action_type}_{part}"))
        types.update(get_types_from_msg(feedback_message_text(action_type), f"{action_type}_FeedbackMessage"))
    return types


@cache
def _typestore_for(folder: str):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for f in sorted(Path(folder).glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"s2l_msgs/msg/{f.stem}"))
    types.update(_action_types(Path(folder).parent / "action"))
    ts.register(types)
    return ts


def typestore():
    """The ROS 2 Jazzy typestore with the s2l_msgs messages and action messages registered.

    Returns:
        A rosbags ``Typestore`` (cached: one per .msg folder; treat it as read-only).
    """
    return _typestore_for(str(msg_dir()))


def make_msg(msgtype: str, **fields: Any):
    """An instance of a typestore message class.

    Args:
        msgtype: the ROS type name, e.g. ``"s2l_msgs/msg/TrialEvent"``.
        **fields: every field of the message.

    Returns:
        The rosbags message object (serialisable with :func:`serialize`).
    """
    return typestore().types[msgtype](**fields)


def time_msg(stamp_ns: int):
    """A ``builtin_interfaces/Time`` of the typestore for a time in ns."""
    sec, nanosec = ns_to_sec_nanosec(stamp_ns)
    return make_msg("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)


def header(stamp_ns: int, frame_id: str = ""):
    """A ``std_msgs/Header`` of the typestore.

    Args:
        stamp_ns: the stamp in ns since the epoch.
        frame_id: the frame.

    Returns:
        The header message.
    """
    return make_msg("std_msgs/msg/Header", stamp=time_msg(stamp_ns), frame_id=frame_id)


def serialize(msg, msgtype: str) -> bytes:
    """CDR bytes of a typestore message (what rclpy publishes and a bag stores)."""
    return bytes(typestore().serialize_cdr(msg, msgtype))


def deserialize(data: bytes, msgtype: str):
    """A typestore message from CDR bytes."""
    return typestore().deserialize_cdr(data, msgtype)


__all__ = ["msg_dir", "action_dir", "ACTION_PARTS", "action_sections", "feedback_message_text", "typestore", "make_msg",
           "time_msg", "header", "serialize", "deserialize"]

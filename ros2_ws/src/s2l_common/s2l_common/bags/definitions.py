r"""Message definitions and type hashes as rosbag2 stores them with each topic.

A bag carries, per type, the complete message definition (``ros2msg`` encoding): the type's .msg
file text, comments included, followed by every type it depends on, depth first in sorted order,
each once, as ``"\n" + "=" * 80 + "\nMSG: pkg/Type\n" + text`` -- what rosbag2's
``LocalMessageDefinitionSource`` writes, read from the same share/<pkg>/msg/<Type>.msg files. Next
to it goes the RIHS01 type-description hash (computed by rosbags from the typestore; the same
value rcl computes). A type whose .msg files are not all installed gets rosbags' generated text
(the same fields, without comments), so it is still self-describing.

Messages of an action (``pkg/action/Regrasp_Feedback``, ``..._FeedbackMessage``: what an action's
``_action/feedback`` topic carries) have no .msg file: their text is the section of the .action
file (comments kept), and for ``<Action>_FeedbackMessage`` its two fields as rosidl generates
them (``unique_identifier_msgs/UUID goal_id``, ``<Action>_Feedback feedback``); dependencies are
named in full (``MSG: s2l_msgs/action/Regrasp_Feedback``). rosbag2 (Jazzy) finds no file for
these types and stores no definition; rosbags' AnyReader reads ours, and the RIHS01 hash is the
one rcl computes. (mcap-ros2-support's decoder refuses any type name with an underscore, so it
cannot decode action messages from any bag; read those with rosbags.)
"""
from __future__ import annotations

import re
import sys
from functools import cache
from pathlib import Path

from .typestore import ACTION_PARTS, action_dir, action_sections, feedback_message_text, msg_dir, typestore

#: The delimiter rosbag2 puts before each dependency's definition.
DEFINITION_SEPARATOR = "=" * 80 + "\n"
# rosbag2's own dependency scan: the type of each field line ("foo_msgs/Bar" in "foo_msgs/Bar[] b");
# comment lines start with '#' and never match.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                         "uint16", "int32", "uint32", "int64", "uint64", "string"})


class _NoMsgFile(LookupError):
    pass


def _parts(type_name: str) -> tuple[str, str, str]:
    """("pkg", "msg", "Type") of "pkg/Type" or "pkg/msg/Type"."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise ValueError(f"{type_name!r} is not a ROS type name like pkg/msg/Type")


def msg_file(type_name: str) -> Path | None:
    """The installed .msg file of a type.

    Args:
        type_name: "pkg/msg/Type" or "pkg/Type".

    Returns:
        s2l_msgs types from :func:`~s2l_common.bags.typestore.msg_dir`, others from the package's
        share directory (ament index, else ``<sys.prefix>/share``, where the ROS wheels put
        them); None when there is no such file.
    """
    pkg, ns, name = _parts(type_name)
    if pkg == "s2l_msgs":
        candidates = [msg_dir() / f"{name}.msg"] if ns == "msg" else []
    else:
        candidates = []
        try:
            from ament_index_python.packages import get_package_share_directory

            candidates.append(Path(get_package_share_directory(pkg)) / ns / f"{name}.msg")
        except Exception:
            pass
        candidates.append(Path(sys.prefix) / "share" / pkg / ns / f"{name}.msg")
    return next((p for p in candidates if p.is_file()), None)


def action_file(action_type: str) -> Path | None:
    """The installed .action file of an action.

    Args:
        action_type: "pkg/action/Action".

    Returns:
        s2l_msgs actions from :func:`~s2l_common.bags.typestore.action_dir`, others from the
        package's share directory (as :func:`msg_file`); None when there is no such file.
    """
    pkg, _, name = _parts(action_type)
    if pkg == "s2l_msgs":
        candidates = [action_dir() / f"{name}.action"]
    else:
        candidates = []
        try:
            from ament_index_python.packages import get_package_share_directory

            candidates.append(Path(get_package_share_directory(pkg)) / "action" / f"{name}.action")
        except Exception:
            pass
        candidates.append(Path(sys.prefix) / "share" / pkg / "action" / f"{name}.action")
    return next((p for p in candidates if p.is_file()), None)


def _action_message_text(type_name: str) -> str | None:
    """The text of a message of an action ("pkg/action/Regrasp_Feedback"), None if unknown."""
    pkg, _, name = _parts(type_name)
    action, _, part = name.partition("_")
    action_type = f"{pkg}/action/{action}"
    if part == "FeedbackMessage":
        return feedback_message_text(action_type) if action_file(action_type) else None
    path = action_file(action_type)
    if part not in ACTION_PARTS or path is None:
        return None
    return action_sections(path.read_text(), str(path))[part]


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t not in _PRIMITIVES:
            deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)   # rosbag2 keeps them in a std::set


def rosbag2_definition(msgtype: str) -> str | None:
    """The complete ``ros2msg`` definition of a type, as rosbag2 builds it from the .msg files.

    Args:
        msgtype: "pkg/msg/Type", or a message of an action ("pkg/action/Regrasp_Feedback", see
            the module doc).

    Returns:
        The text, or None when the .msg (or .action) file of the type or of one of its
        dependencies is not installed.
    """
    seen: set[str] = set()

    def text_of(type_name: str) -> str:
        if _parts(type_name)[1] == "action":
            text = _action_message_text(type_name)
        else:
            path = msg_file(type_name)
            text = path.read_bytes().decode() if path is not None else None
        if text is None:
            raise _NoMsgFile(type_name)
        for dep in _dependencies(text, _parts(type_name)[0]):
            if dep not in seen:
                seen.add(dep)
                text += "\n" + DEFINITION_SEPARATOR + f"MSG: {dep}\n" + text_of(dep)
        return text

    try:
        return text_of(msgtype)
    except _NoMsgFile:
        return None


@cache
def _definition(msgtype: str, folder: str) -> tuple[str, str]:
    ts = typestore()
    if msgtype not in ts.types:
        raise KeyError(f"type {msgtype!r} has no definition in the typestore (ROS 2 Jazzy + s2l_msgs)")
    text = rosbag2_definition(msgtype)
    if text is None:
        text = ts.generate_msgdef(msgtype, ros_version=2)[0]
    return text, ts.hash_rihs01(msgtype)


def type_definition(msgtype: str) -> tuple[str, str]:
    """(complete message definition, RIHS01 hash) of a type, for a bag's schema and metadata.

    Args:
        msgtype: "pkg/msg/Type".

    Returns:
        The ``ros2msg`` text (rosbag2's, see the module doc) and ``"RIHS01_<hex>"``.

    Raises:
        KeyError: the type is not in the typestore (ROS 2 Jazzy + s2l_msgs), so no reader could
            decode it from the bag.
    """
    return _definition(msgtype, str(msg_dir()))


__all__ = ["DEFINITION_SEPARATOR", "msg_file", "action_file", "rosbag2_definition", "type_definition"]

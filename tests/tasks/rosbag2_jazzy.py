"""The rosbag2 Jazzy bag schema, written down from rosbag2's own code (branch jazzy):

- ``rosbag2_storage/include/rosbag2_storage/yaml.hpp``: ``convert<BagMetadata>`` (the keys of
  ``rosbag2_bagfile_information``, version 9), ``convert<TopicMetadata>`` (name, type,
  serialization_format, offered_qos_profiles as a YAML sequence from version 9 on,
  type_description_hash), ``convert<TopicInformation>``, ``convert<FileInformation>``, the
  ``nanoseconds`` / ``nanoseconds_since_epoch`` wrappers, ``custom_data`` a string map;
- ``rosbag2_storage/src/rosbag2_storage/qos.cpp``: ``convert<rclcpp::QoS>`` (the nine keys of an
  offered profile; policies as rmw's strings from version 9 on; durations ``{sec, nsec}``);
- ``rosbag2_storage_mcap/src/mcap_storage.cpp``: the MCAP channel metadata
  (``offered_qos_profiles`` as YAML text, ``topic_type_hash``) and the ``rosbag2`` metadata
  record holding ``serialized_metadata``.

``problems_*`` return a list of what differs (empty: the bag follows the schema), so a test
names every deviation at once.
"""
from __future__ import annotations

import re
from typing import Any

#: convert<BagMetadata>::encode, in its order
BAG_KEYS = ["version", "storage_identifier", "duration", "starting_time", "message_count",
            "topics_with_message_count", "compression_format", "compression_mode",
            "relative_file_paths", "files", "custom_data", "ros_distro"]
TOPIC_KEYS = ["name", "type", "serialization_format", "offered_qos_profiles", "type_description_hash"]
FILE_KEYS = ["path", "starting_time", "duration", "message_count"]
QOS_KEYS = ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
# rmw/src/qos_string_conversions.c (what rosbag2 writes and reads from version 9 on)
POLICY_VALUES = {
    "history": {"system_default", "keep_last", "keep_all", "unknown"},
    "reliability": {"system_default", "reliable", "best_effort", "unknown", "best_available"},
    "durability": {"system_default", "transient_local", "volatile", "unknown", "best_available"},
    "liveliness": {"system_default", "automatic", "manual_by_topic", "unknown", "best_available"},
}
RIHS01 = re.compile(r"^RIHS01_[0-9a-f]{64}$")
ROS_TYPE = re.compile(r"^[a-z][a-z0-9_]*/(msg|srv|action)/[A-Z][A-Za-z0-9]*$")


def _int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _keys(where: str, node: Any, keys: list[str]) -> list[str]:
    if not isinstance(node, dict):
        return [f"{where}: expected a mapping, got {node!r}"]
    missing, extra = [k for k in keys if k not in node], sorted(set(node) - set(keys))
    out = [f"{where}: missing {k!r}" for k in missing]
    return out + [f"{where}: {k!r} is not a rosbag2 Jazzy key" for k in extra]


def _wrapped_int(where: str, node: Any, key: str) -> list[str]:
    if not isinstance(node, dict) or set(node) != {key} or not _int(node[key]) or node[key] < 0:
        return [f"{where}: expected {{{key}: <uint64>}}, got {node!r}"]
    return []


def _duration(where: str, node: Any) -> list[str]:
    if not isinstance(node, dict) or set(node) != {"sec", "nsec"} or not all(_int(v) for v in node.values()):
        return [f"{where}: expected {{sec: <int>, nsec: <int>}}, got {node!r}"]
    return []


def problems_qos(where: str, qos: Any) -> list[str]:
    """What differs from convert<rclcpp::QoS> (version 9) in one offered profile."""
    out = _keys(where, qos, QOS_KEYS)
    if out:
        return out
    for key, allowed in POLICY_VALUES.items():
        if qos[key] not in allowed:
            out.append(f"{where}.{key}: {qos[key]!r} is not one of {sorted(allowed)}")
    if not _int(qos["depth"]) or qos["depth"] < 0:
        out.append(f"{where}.depth: expected an integer >= 0, got {qos['depth']!r}")
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        out += _duration(f"{where}.{key}", qos[key])
    if not isinstance(qos["avoid_ros_namespace_conventions"], bool):
        out.append(f"{where}.avoid_ros_namespace_conventions: expected a bool")
    return out


def problems_bag_information(info: Any) -> list[str]:
    """What differs from convert<BagMetadata> (version 9) in a ``rosbag2_bagfile_information``."""
    out = _keys("rosbag2_bagfile_information", info, BAG_KEYS)
    if out:
        return out
    if info["version"] != 9:
        out.append(f"version: {info['version']!r}, Jazzy writes 9")
    for key in ("storage_identifier", "compression_format", "compression_mode", "ros_distro"):
        if not isinstance(info[key], str):
            out.append(f"{key}: expected a string, got {info[key]!r}")
    out += _wrapped_int("duration", info["duration"], "nanoseconds")
    out += _wrapped_int("starting_time", info["starting_time"], "nanoseconds_since_epoch")
    if not _int(info["message_count"]):
        out.append(f"message_count: expected an integer, got {info['message_count']!r}")
    custom = info["custom_data"]
    if custom is not None and not (isinstance(custom, dict) and all(isinstance(k, str) and isinstance(v, str)
                                                                    for k, v in custom.items())):
        out.append(f"custom_data: expected a string map or null, got {custom!r}")
    if not (isinstance(info["relative_file_paths"], list)
            and all(isinstance(p, str) for p in info["relative_file_paths"])):
        out.append("relative_file_paths: expected a list of strings")
    for k, f in enumerate(info["files"] if isinstance(info["files"], list) else []):
        where = f"files[{k}]"
        problems = _keys(where, f, FILE_KEYS)
        if not problems:
            problems += _wrapped_int(f"{where}.starting_time", f["starting_time"], "nanoseconds_since_epoch")
            problems += _wrapped_int(f"{where}.duration", f["duration"], "nanoseconds")
            if not isinstance(f["path"], str) or not _int(f["message_count"]):
                problems.append(f"{where}: path must be a string and message_count an integer")
        out += problems
    topics = info["topics_with_message_count"]
    if not isinstance(topics, list):
        return out + ["topics_with_message_count: expected a sequence"]
    for k, t in enumerate(topics):
        where = f"topics_with_message_count[{k}]"
        problems = _keys(where, t, ["topic_metadata", "message_count"])
        if problems:
            out += problems
            continue
        meta = t["topic_metadata"]
        name = meta.get("name", "?") if isinstance(meta, dict) else "?"
        where = f"topic {name}"
        problems = _keys(where, meta, TOPIC_KEYS)
        if not problems:
            if not ROS_TYPE.match(str(meta["type"])):
                problems.append(f"{where}: type {meta['type']!r} is not pkg/msg/Type")
            if not RIHS01.match(str(meta["type_description_hash"])):
                problems.append(f"{where}: type_description_hash {meta['type_description_hash']!r} "
                                "is not RIHS01_<64 hex>")
            qos = meta["offered_qos_profiles"]
            if not isinstance(qos, list):   # a YAML sequence from version 9 on (a string before)
                problems.append(f"{where}: offered_qos_profiles must be a sequence, got {qos!r}")
            else:
                for j, q in enumerate(qos):
                    problems += problems_qos(f"{where}.offered_qos_profiles[{j}]", q)
        out += problems
    # what rosbag2 derives from the files must add up
    if isinstance(info["files"], list) and not out:
        if info["relative_file_paths"] != [f["path"] for f in info["files"]]:
            out.append("relative_file_paths differ from files[].path")
        if sum(f["message_count"] for f in info["files"]) != info["message_count"]:
            out.append("files[].message_count do not add up to message_count")
        if sum(t["message_count"] for t in topics) != info["message_count"]:
            out.append("topics_with_message_count[].message_count do not add up to message_count")
    return out


__all__ = ["problems_bag_information", "problems_qos", "BAG_KEYS", "TOPIC_KEYS", "QOS_KEYS"]

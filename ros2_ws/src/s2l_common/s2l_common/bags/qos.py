"""Offered QoS profiles as a bag records them (rosbag2 metadata v9 form) and as rclpy uses them.

One profile is a plain dict (``qos_dict``): what metadata.yaml lists under
``offered_qos_profiles`` and what the MCAP channel metadata holds as YAML. Topics of the topic
table get their table QoS (``offered_qos``); the conversions to and from rclpy ``QoSProfile``
are duck-typed on the enum names, and import rclpy only when a profile is built.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..topics import qos_policies

#: rmw's infinite duration (RMW_DURATION_INFINITE, 2^63 - 1 ns), as a Jazzy rosbag2 recording
#: writes it for the deadline, lifespan and lease of an offer (what rmw reports for a publisher
#: that sets none). rosbag2 also reads Foxy's {2147483647, 4294967295} as infinite, which the
#: bags recorded before this constant changed hold.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}


def qos_dict(reliability: str, durability: str, depth: int, history: str = "keep_last") -> dict:
    """One offered QoS profile in the rosbag2 metadata v9 form (what rosbags' ``parse_qos`` reads).

    Args:
        reliability: "reliable" or "best_effort".
        durability: "volatile" or "transient_local".
        depth: history depth.
        history: "keep_last" or "keep_all".

    Returns:
        The profile mapping (deadline, lifespan and lease infinite, liveliness automatic).
    """
    return {"history": history, "depth": int(depth), "reliability": reliability,
            "durability": durability, "deadline": dict(INFINITE_DURATION),
            "lifespan": dict(INFINITE_DURATION), "liveliness": "automatic",
            "liveliness_lease_duration": dict(INFINITE_DURATION),
            "avoid_ros_namespace_conventions": False}


def offered_qos(topic: str) -> list[dict]:
    """The offered QoS profiles a bag records for a topic of the topic table.

    Args:
        topic: a topic name.

    Returns:
        ``[qos_dict(...)]`` with the table's QoS for /s2l topics, /diagnostics and /clock;
        ``[]`` for any other topic (its publishers' QoS is not known here).
    """
    try:
        reliability, durability, depth = qos_policies(topic)
    except ValueError:
        return []
    return [qos_dict(reliability, durability, depth)]


def offered_from_profile(profile: Any) -> dict:
    """The bag form of an rclpy ``QoSProfile`` (e.g. the one a recorder subscribed with).

    Args:
        profile: anything with ``reliability``, ``durability``, ``history`` enums and ``depth``.

    Returns:
        A :func:`qos_dict` mapping.
    """
    reliability = "best_effort" if profile.reliability.name.lower() == "best_effort" else "reliable"
    durability = "transient_local" if profile.durability.name.lower() == "transient_local" else "volatile"
    history = "keep_all" if profile.history.name.lower() == "keep_all" else "keep_last"
    return qos_dict(reliability, durability, profile.depth, history)


def profile_from_offered(offered: Mapping[str, Any]):
    """The rclpy ``QoSProfile`` of a recorded offered profile (e.g. to republish a topic).

    Args:
        offered: a :func:`qos_dict` mapping (as :func:`~s2l_common.bags.reading.bag_summary`
            returns them); unknown or missing policies fall back to reliable / volatile.

    Returns:
        A keep-last ``QoSProfile`` (depth at least 1).
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(1, int(offered.get("depth") or 10)),
        reliability=ReliabilityPolicy.BEST_EFFORT if offered.get("reliability") == "best_effort"
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if offered.get("durability") == "transient_local"
        else DurabilityPolicy.VOLATILE)


__all__ = ["INFINITE_DURATION", "qos_dict", "offered_qos", "offered_from_profile", "profile_from_offered"]

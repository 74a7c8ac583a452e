"""What a bag says about itself: topic metadata, file summaries and the rosbag2 ``metadata.yaml``.

Per-topic metadata (type, offered QoS, definition, hash), per-file summaries, and the rosbag2
``metadata.yaml`` (version 9, storage mcap) built from them.

YAML is written with ruamel.yaml, the library rosbags uses, so the files look like rosbags' own.
"""
from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from io import StringIO
from pathlib import Path
from typing import Any

from ..topics import DIAGNOSTICS, TOPICS
from .definitions import type_definition

#: Topics of the live graph and their types (what a recording of the rig holds), from the one
#: topic table (s2l_common.topics), plus /diagnostics.
S2L_TOPICS: dict[str, str] = {**{t.name: t.type for t in TOPICS.values()}, DIAGNOSTICS.name: DIAGNOSTICS.type}

METADATA_FILE = "metadata.yaml"


def _yaml():
    from ruamel.yaml import YAML

    y = YAML(typ="safe")
    y.default_flow_style = False
    return y


def dump_yaml(data: Any) -> str:
    """``data`` as block-style YAML text (ruamel.yaml, as rosbags writes it)."""
    s = StringIO()
    _yaml().dump(data, s)
    return s.getvalue()


def load_yaml(text: str) -> Any:
    """YAML text -> Python data (ruamel.yaml safe loader)."""
    return _yaml().load(text)


@dataclass
class TopicInfo:
    """One topic of a bag: name, type, offered QoS profiles, message definition and RIHS01 hash.

    The QoS profiles are in ``qos.qos_dict`` form; the definition and hash are looked up from the
    type when not given (KeyError for a type outside the typestore).
    """

    name: str
    type: str
    qos: list = field(default_factory=list)
    definition: str = ""
    rihs01: str = ""

    def __post_init__(self):
        if not self.definition:
            self.definition, self.rihs01 = type_definition(self.type)


@dataclass
class FileSummary:
    """One .mcap file of a bag as metadata.yaml lists it."""

    path: str                       # relative to the bag folder
    counts: dict = field(default_factory=dict)   # topic -> messages
    start_ns: int | None = None
    end_ns: int | None = None

    @property
    def message_count(self) -> int:
        """Messages in the file, all topics together."""
        return sum(self.counts.values())

    def add(self, topic: str, t_ns: int) -> None:
        """Count one message of ``topic`` logged at ``t_ns``."""
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.start_ns = t_ns if self.start_ns is None else min(self.start_ns, t_ns)
        self.end_ns = t_ns if self.end_ns is None else max(self.end_ns, t_ns)


def topic_totals(files: Iterable[FileSummary]) -> dict[str, int]:
    """Messages per topic over several files."""
    totals: dict[str, int] = {}
    for f in files:
        for t, n in f.counts.items():
            totals[t] = totals.get(t, 0) + n
    return totals


def bag_information(files: list[FileSummary], topics: dict[str, TopicInfo]) -> dict:
    """The ``rosbag2_bagfile_information`` mapping (rosbag2 metadata version 9) of a bag.

    Args:
        files: the bag's files, in split order.
        topics: topic name -> TopicInfo; topics without messages are left out.

    Returns:
        The mapping metadata.yaml holds under ``rosbag2_bagfile_information``.
    """
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    totals = topic_totals(files)
    return {
        "version": 9,
        "storage_identifier": "mcap",
        "relative_file_paths": [f.path for f in files],
        "duration": {"nanoseconds": (max(ends) - start) if ends else 0},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(totals.values()),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": "cdr",
                                "offered_qos_profiles": list(t.qos),
                                "type_description_hash": t.rihs01},
             "message_count": totals.get(t.name, 0)}
            for t in topics.values() if t.name in totals],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": f.path,
                   "starting_time": {"nanoseconds_since_epoch": f.start_ns or 0},
                   "duration": {"nanoseconds": (f.end_ns - f.start_ns) if f.start_ns is not None else 0},
                   "message_count": f.message_count} for f in files],
        "custom_data": None,
        "ros_distro": "jazzy",
    }


def write_metadata(folder: str | os.PathLike, files: list[FileSummary],
                   topics: dict[str, TopicInfo]) -> Path:
    """Write ``folder/metadata.yaml`` atomically (tmp + rename: a kill never leaves half a file).

    Args:
        folder: the bag folder.
        files: its files, in split order.
        topics: its topics.

    Returns:
        The path written.
    """
    text = dump_yaml({"rosbag2_bagfile_information": bag_information(files, topics)})
    target = Path(folder) / METADATA_FILE
    tmp = target.with_suffix(".yaml.tmp")
    tmp.write_text(text, "utf8")
    os.replace(tmp, target)
    return target


def read_metadata(folder: str | os.PathLike) -> dict:
    """The ``rosbag2_bagfile_information`` mapping of a bag folder's metadata.yaml.

    Raises:
        OSError: the file cannot be read.
        KeyError: it is not rosbag2 bag information.
    """
    return load_yaml((Path(folder) / METADATA_FILE).read_text())["rosbag2_bagfile_information"]


__all__ = ["S2L_TOPICS", "METADATA_FILE", "dump_yaml", "load_yaml", "TopicInfo", "FileSummary",
           "topic_totals", "bag_information", "write_metadata", "read_metadata"]

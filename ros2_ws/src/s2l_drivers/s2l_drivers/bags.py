"""rosbag2 (MCAP storage, CDR) bag I/O for shake2learn, shared by the simulator, the recorder
and offline training. No rclpy: it uses ``rosbags`` (pure Python).

API::

    from s2l_drivers.bags import BagWriter, S2L_TOPICS, typestore, make_msg, header

    ts = typestore()                                  # ROS 2 Jazzy + s2l_msgs types
    with BagWriter("out/bag") as bag:                 # refuses an existing folder
        msg = make_msg("s2l_msgs/msg/TrialEvent", header=header(stamp_ns, ""),
                       trial_id="x", kind=0, container="bar", payload_mass_g=60.0,
                       label="+3", detail="")
        bag.write("/s2l/trial/events", msg, stamp_ns)  # log time [ns]; type from S2L_TOPICS
        bag.write_raw("/s2l/bending/raw", cdr_bytes, stamp_ns)  # e.g. rclpy serialized bytes

    for topic, msgtype, t_ns, msg in read_messages("out/bag"):   # AnyReader, deserialized
        ...

The bag is the rosbag2 layout (a folder with metadata.yaml and one .mcap file, version 9); the
message definitions are embedded (rosbag2 format: .msg text plus dependencies) with RIHS01
type hashes, so ``ros2 bag``, rosbags' AnyReader and the mcap readers all read it.

The .msg files of s2l_msgs are found in the installed share directory
(ament_index_python ``get_package_share_directory('s2l_msgs')/msg``) when that works, else in the
source tree (``ros2_ws/src/s2l_msgs/msg`` next to this package); ``S2L_MSGS_DIR`` overrides both.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

from rosbags.rosbag2 import StoragePlugin, Writer
from s2l_common.topics import DIAGNOSTICS as _DIAGNOSTICS
from s2l_common.topics import TOPICS as _TOPICS
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

#: Topics of the live graph and their types (what a recording of the rig contains), from the
#: one topic table (s2l_common.topics), plus /diagnostics.
S2L_TOPICS: dict[str, str] = {
    **{t.name: t.type for t in _TOPICS.values()},
    _DIAGNOSTICS.name: _DIAGNOSTICS.type,
}

TRIAL_EVENT_KINDS = {"SHAKE_START": 0, "SHAKE_END": 1, "WINDOW_END": 2, "ABORTED": 3}


def msg_dir() -> Path:
    """Folder with the s2l_msgs .msg files (installed share dir, else the source tree)."""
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
    except Exception:  # noqa: BLE001 - ImportError, PackageNotFoundError, ...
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


@lru_cache(maxsize=None)
def _typestore_for(folder: str):
    ts = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for f in sorted(Path(folder).glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"s2l_msgs/msg/{f.stem}"))
    ts.register(types)
    return ts


def typestore():
    """The ROS 2 Jazzy typestore with the s2l_msgs messages registered (cached)."""
    return _typestore_for(str(msg_dir()))


def make_msg(msgtype: str, **fields: Any):
    """Instantiate a message class of the typestore, e.g. make_msg("std_msgs/msg/Header", ...)."""
    return typestore().types[msgtype](**fields)


def time_msg(stamp_ns: int):
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return make_msg("builtin_interfaces/msg/Time", sec=sec, nanosec=nsec)


def header(stamp_ns: int, frame_id: str = ""):
    """std_msgs/Header with the stamp given in ns since the epoch."""
    return make_msg("std_msgs/msg/Header", stamp=time_msg(stamp_ns), frame_id=frame_id)


def stamp_ns(hdr) -> int:
    """Header (or Time) -> ns."""
    t = getattr(hdr, "stamp", hdr)
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def serialize(msg, msgtype: str) -> bytes:
    return bytes(typestore().serialize_cdr(msg, msgtype))


def deserialize(data: bytes, msgtype: str):
    return typestore().deserialize_cdr(data, msgtype)


class BagWriter:
    """A rosbag2 MCAP bag being written (context manager).

    topics: topic -> type; defaults to S2L_TOPICS. Connections are created lazily on the first
    message of a topic, so a bag contains only the topics actually written.
    """

    def __init__(self, path: str | os.PathLike, topics: Mapping[str, str] | None = None):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"bag folder {self.path} already exists; choose a new folder")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.topics = dict(S2L_TOPICS if topics is None else topics)
        self.ts = typestore()
        self._w = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._w.open()
        self._conns: dict = {}
        self.counts: dict[str, int] = {}

    def connection(self, topic: str, msgtype: str | None = None):
        c = self._conns.get(topic)
        if c is None:
            msgtype = msgtype or self.topics.get(topic)
            if msgtype is None:
                raise KeyError(f"unknown topic {topic!r}: give its type (topics={{...}} or msgtype=)")
            c = self._w.add_connection(topic, msgtype, typestore=self.ts)
            self._conns[topic] = c
            self.counts[topic] = 0
        return c

    def write(self, topic: str, msg, log_time_ns: int, msgtype: str | None = None) -> None:
        conn = self.connection(topic, msgtype)
        self._w.write(conn, int(log_time_ns), self.ts.serialize_cdr(msg, conn.msgtype))
        self.counts[topic] += 1

    def write_raw(self, topic: str, data: bytes, log_time_ns: int, msgtype: str | None = None) -> None:
        conn = self.connection(topic, msgtype)
        self._w.write(conn, int(log_time_ns), data)
        self.counts[topic] += 1

    def close(self) -> None:
        if self._w is not None:
            self._w.close()
            self._w = None

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_messages(path: str | os.PathLike, topics: Iterable[str] | None = None
                  ) -> Iterator[tuple[str, str, int, Any]]:
    """(topic, msgtype, log_time_ns, message) of a bag in log-time order (rosbags AnyReader;
    types come from the definitions embedded in the bag)."""
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(path)], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in set(topics)]
        for conn, t, raw in reader.messages(connections=conns):
            yield conn.topic, conn.msgtype, t, reader.deserialize(raw, conn.msgtype)

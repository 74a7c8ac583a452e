"""The project's one bag layer: rosbag2 folders with MCAP storage and CDR messages, no rclpy.

- ``typestore``: the typestore every bag is written and read with (ROS 2 Jazzy + s2l_msgs),
  message construction and (de)serialisation;
- ``definitions``: message definitions (with comments, as rosbag2 stores them) and RIHS01 hashes;
- ``qos``: offered QoS profiles, from the topic table and to/from rclpy profiles;
- ``metadata``: topic and file metadata, metadata.yaml;
- ``writing``: ``McapFile`` (one file, raw CDR; the recorder's crash-safe recordings build on it)
  and ``BagWriter`` (a one-file bag: the simulator's generator, ``s2l-track``);
- ``reading``: the only ``AnyReader`` opening: ``bag_summary``, ``read_messages``, ``raw_messages``;
- ``digest``: SHA-256 of bag folders and files (provenance).

The names below are the common entry points; the modules hold the rest.
"""
from .metadata import S2L_TOPICS, TopicInfo
from .reading import BagReadError, bag_summary, open_bag, raw_messages, read_messages
from .typestore import deserialize, header, make_msg, serialize, typestore
from .writing import BagWriter

__all__ = ["S2L_TOPICS", "TopicInfo", "BagReadError", "bag_summary", "open_bag", "raw_messages",
           "read_messages", "deserialize", "header", "make_msg", "serialize", "typestore", "BagWriter"]

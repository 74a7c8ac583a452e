"""Reading a bag back the two ways the tests check every bag: rosbags (the project's bag layer)
and the mcap reader on its own, with nothing but what the files embed.

The mcap reader decodes with mcap-ros2-support's decoder, which refuses type names with an
underscore, so it cannot decode the messages of an action (``s2l_msgs/action/Regrasp_FeedbackMessage``):
those are decoded from the file's own embedded ``ros2msg`` schema by rosbags' msg parser on an
empty typestore (still only what the file holds).
"""
from __future__ import annotations

from pathlib import Path

import yaml


def _schema_decoder(schema):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.EMPTY)
    ts.register(get_types_from_msg(schema.data.decode(), schema.name))
    return lambda data: ts.deserialize_cdr(data, schema.name)


def read_mcap(folder: Path) -> dict[str, list]:
    """topic -> decoded messages of every file of the bag (mcap reader, ros2 decoder), checking
    the profile and the embedded ros2msg schemas on the way."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for name in meta["relative_file_paths"]:
        ros2 = DecoderFactory()   # one per file: it caches its decoders by the file's schema ids
        with open(folder / name, "rb") as f:
            reader = make_reader(f)
            assert reader.get_header().profile == "ros2"
            summary = reader.get_summary()
            assert all(s.encoding == "ros2msg" and s.data for s in summary.schemas.values())
            assert all(c.message_encoding == "cdr" for c in summary.channels.values())
            decoders: dict[int, object] = {}
            for schema, channel, message in reader.iter_messages():
                decode = decoders.get(schema.id)
                if decode is None:
                    decode = decoders[schema.id] = (_schema_decoder(schema) if "/action/" in schema.name
                                                    else ros2.decoder_for("cdr", schema))
                out.setdefault(channel.topic, []).append(decode(message.data))
    return out


def read_rosbags(folder: Path) -> dict[str, list]:
    """topic -> messages of the bag, through the bag layer (rosbags' AnyReader)."""
    from s2l_common.bags import read_messages

    out: dict[str, list] = {}
    for topic, _type, _t, msg in read_messages(folder):
        out.setdefault(topic, []).append(msg)
    return out


def bag_topics(folder: Path) -> dict[str, dict]:
    """topic -> its metadata.yaml entry (topic_metadata and message_count)."""
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}

"""The bag layer (s2l_common.bags): definitions as rosbag2 stores them, one writer's bags read back
by rosbags and by the mcap reader (real libraries, no fakes), metadata and QoS from the topic
table, and the bags the project wrote before (tests/fixtures/bags) still read."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from s2l_common import bags
from s2l_common.bags.definitions import DEFINITION_SEPARATOR, msg_file, type_definition
from s2l_common.bags.qos import offered_from_profile, offered_qos, profile_from_offered, qos_dict
from s2l_common.bags.reading import BagReadError, bag_summary, raw_messages, read_messages
from s2l_common.contract import SHAKE_END
from s2l_common.topics import TOPICS

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "bags"
T0 = 1_797_000_000_000_000_000


def test_definition_is_the_msg_text_then_each_dependency_once():
    text, rihs01 = type_definition("s2l_msgs/msg/SimTruth")
    own = msg_file("s2l_msgs/msg/SimTruth").read_text()
    assert text.startswith(own) and "# Ground truth from the simulated rig" in text  # comments kept
    parts = text.split("\n" + DEFINITION_SEPARATOR)
    assert parts[0] == own
    names = [p.split("\n", 1)[0] for p in parts[1:]]
    # depth first, each dependency in sorted order, each once (rosbag2's LocalMessageDefinitionSource)
    assert names == ["MSG: geometry_msgs/Point", "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert parts[2].split("\n", 1)[1] == msg_file("std_msgs/msg/Header").read_text()
    assert rihs01 == bags.typestore().hash_rihs01("s2l_msgs/msg/SimTruth") and rihs01.startswith("RIHS01_")


@pytest.mark.parametrize("msgtype", sorted({t.type for t in TOPICS.values()} | {"diagnostic_msgs/msg/DiagnosticArray"}))
def test_definitions_parse_to_the_typestore_types(msgtype):
    """A reader building its types from the stored text gets the typestore's type (same hash)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    text, rihs01 = type_definition(msgtype)
    ts = get_typestore(Stores.EMPTY)
    ts.register(get_types_from_msg(text, msgtype))
    assert ts.hash_rihs01(msgtype) == rihs01


def test_action_messages_have_the_action_file_sections_as_definitions(tmp_path):
    """An action's FeedbackMessage: its two fields as rosidl generates them, then the feedback
    section of the .action file (comments kept) and the UUID; written by BagWriter and read back
    with rosbags and with the mcap reader from the bag alone."""
    from bag_checks import read_mcap, read_rosbags
    from s2l_common.bags.definitions import action_file
    from s2l_common.bags.typestore import action_sections

    text, rihs01 = type_definition("s2l_msgs/action/Regrasp_FeedbackMessage")
    sections = action_sections(action_file("s2l_msgs/action/Regrasp").read_text())
    parts = text.split("\n" + DEFINITION_SEPARATOR)
    assert parts[0] == "unique_identifier_msgs/UUID goal_id\ns2l_msgs/action/Regrasp_Feedback feedback\n"
    assert parts[1] == "MSG: s2l_msgs/action/Regrasp_Feedback\n" + sections["Feedback"]
    assert "# Current sequencer state" in parts[1] and parts[2].startswith("MSG: unique_identifier_msgs/UUID\n")
    assert rihs01 == bags.typestore().hash_rihs01("s2l_msgs/action/Regrasp_FeedbackMessage")
    goal_text, _ = type_definition("s2l_msgs/action/CollectTrials_Goal")
    assert "uint32 count" in goal_text and "float32 payload_mass_g" in goal_text and "collected" not in goal_text

    msg = bags.make_msg("s2l_msgs/action/Regrasp_FeedbackMessage",
                        goal_id=bags.make_msg("unique_identifier_msgs/msg/UUID", uuid=np.arange(16, dtype=np.uint8)),
                        feedback=bags.make_msg("s2l_msgs/action/Regrasp_Feedback", state="SHAKE", detail="x"))
    with bags.BagWriter(tmp_path / "bag") as w:
        w.write("/s2l/regrasp/_action/feedback", msg, T0)
    for got in (read_rosbags(tmp_path / "bag"), read_mcap(tmp_path / "bag")):
        (back,) = got["/s2l/regrasp/_action/feedback"]
        assert back.feedback.state == "SHAKE" and list(back.goal_id.uuid) == list(range(16))


def test_a_malformed_action_file_is_named():
    from s2l_common.bags.typestore import action_sections

    with pytest.raises(ValueError, match="broken.action: an .action file has 3 sections"):
        action_sections("int32 a\n---\nint32 b\n", "broken.action")


def test_unknown_type_has_no_definition():
    with pytest.raises(KeyError, match="no definition in the typestore"):
        type_definition("nope_msgs/msg/Nothing")


def write_sample_bag(path: Path):
    block = bags.make_msg("s2l_msgs/msg/SensorBlock", header=bags.header(T0, "daq"),
                          channel_names=["a", "b"], sample_rate_hz=1000.0, first_sample_index=7,
                          num_samples=2, data=np.array([1, 2, 3, 4], np.float32), unit="V")
    event = bags.make_msg("s2l_msgs/msg/TrialEvent", header=bags.header(T0 + 5), trial_id="t1",
                          kind=SHAKE_END, container="bar", payload_mass_g=60.0, label="+3", detail="")
    with bags.BagWriter(path) as w:
        w.write("/s2l/bending/raw", block, T0 + 2_000_000)
        w.write("/s2l/trial/events", event, T0 + 3_000_000)
        w.write_raw("/s2l/bending/raw", bags.serialize(block, "s2l_msgs/msg/SensorBlock"), T0 + 4_000_000)
        counts = w.counts
    return counts


def test_bag_writer_output_reads_back_with_rosbags_and_mcap(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "bag"
    assert write_sample_bag(bag) == {"/s2l/bending/raw": 2, "/s2l/trial/events": 1}
    assert sorted(p.name for p in bag.iterdir()) == ["bag_0.mcap", "metadata.yaml"]
    # rosbags, with nothing but the definitions in the bag (no default typestore)
    with AnyReader([bag]) as r:
        got = [(c.topic, t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages()]
    assert [(topic, t - T0) for topic, t, _ in got] == [
        ("/s2l/bending/raw", 2_000_000), ("/s2l/trial/events", 3_000_000), ("/s2l/bending/raw", 4_000_000)]
    assert list(got[0][2].data) == [1, 2, 3, 4] and got[1][2].label == "+3" and got[1][2].kind == SHAKE_END
    # the mcap reader with the ROS 2 decoder, from the schemas (full definitions with comments)
    with open(bag / "bag_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        schemas = {s.name: s for s in reader.get_summary().schemas.values()}
        assert schemas["s2l_msgs/msg/SensorBlock"].encoding == "ros2msg"
        assert b"# A block of consecutive samples" in schemas["s2l_msgs/msg/SensorBlock"].data
        decoded = [(ch.topic, m) for _, ch, _, m in reader.iter_decoded_messages()]
    assert decoded[1][1].trial_id == "t1" and decoded[2][1].first_sample_index == 7


def test_metadata_lists_table_qos_hashes_and_files(tmp_path):
    bag = tmp_path / "bag"
    write_sample_bag(bag)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert (meta["version"], meta["storage_identifier"], meta["message_count"]) == (9, "mcap", 3)
    assert meta["relative_file_paths"] == ["bag_0.mcap"] and meta["files"][0]["message_count"] == 3
    assert meta["starting_time"]["nanoseconds_since_epoch"] == T0 + 2_000_000
    assert meta["duration"]["nanoseconds"] == 2_000_000
    by_topic = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
    events = by_topic["/s2l/trial/events"]
    assert events["offered_qos_profiles"] == offered_qos("/s2l/trial/events")
    assert (events["offered_qos_profiles"][0]["durability"], events["offered_qos_profiles"][0]["depth"]) == \
        ("transient_local", 50)
    assert events["type_description_hash"] == bags.typestore().hash_rihs01("s2l_msgs/msg/TrialEvent")


def test_summary_and_raw_messages(tmp_path):
    bag = tmp_path / "bag"
    write_sample_bag(bag)
    s = bag_summary(bag)
    assert (s.message_count, s.start_ns, s.end_ns, s.duration_ns) == (3, T0 + 2_000_000, T0 + 4_000_000, 2_000_000)
    assert s.topics["/s2l/bending/raw"].count == 2 and s.topics["/s2l/bending/raw"].type == "s2l_msgs/msg/SensorBlock"
    assert s.topics["/s2l/trial/events"].qos == offered_qos("/s2l/trial/events")
    raw = list(raw_messages(bag, ["/s2l/bending/raw"], start_ns=T0 + 3_000_000))
    assert [(topic, t - T0) for topic, t, _ in raw] == [("/s2l/bending/raw", 4_000_000)]
    assert bags.deserialize(raw[0][2], "s2l_msgs/msg/SensorBlock").first_sample_index == 7


def test_not_a_bag_is_refused_with_the_reason(tmp_path):
    with pytest.raises(BagReadError, match="not a rosbag2 folder with metadata.yaml$"):
        bag_summary(tmp_path / "missing")
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "killed_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(BagReadError, match="s2l-bag recover"):
        list(read_messages(killed))
    with pytest.raises(FileExistsError, match="already exists"):
        bags.BagWriter(killed)


def test_a_damaged_file_is_a_bag_read_error_when_it_is_read(tmp_path):
    """A bag whose index is fine but one chunk's bytes are not: the summary reads, the messages
    end in one BagReadError naming the bag (not rosbags' own exception)."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    bag = tmp_path / "bag"
    with bags.BagWriter(bag) as w:
        for i in range(3):
            event = bags.make_msg("s2l_msgs/msg/TrialEvent", header=bags.header(T0 + i), trial_id=f"t{i}",
                                  kind=SHAKE_END, container="bar", payload_mass_g=60.0, label="+3", detail="")
            w.write("/s2l/trial/events", event, T0 + i)
    path = bag / "bag_0.mcap"
    with open(path, "rb") as f:
        chunk_end = next(f.tell() for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk))
    data = bytearray(path.read_bytes())
    data[chunk_end - 10] ^= 0xFF                 # inside the chunk's records: its CRC fails
    path.write_bytes(bytes(data))
    assert bag_summary(bag).message_count == 3   # the index does not see it
    for read in (read_messages, raw_messages):
        with pytest.raises(BagReadError, match=f"cannot read bag {bag} .*checksum"):
            list(read(bag))


def test_files_that_metadata_does_not_list_are_named(tmp_path):
    from s2l_common.bags.reading import unlisted_files

    bag = tmp_path / "bag"
    write_sample_bag(bag)
    assert unlisted_files(bag) == [] and bag_summary(bag).unlisted == []
    (bag / "bag_1.mcap").write_bytes(b"")        # a recorder killed right after a split
    assert unlisted_files(bag) == [bag / "bag_1.mcap"]
    summary = bag_summary(bag)
    assert summary.unlisted == [bag / "bag_1.mcap"] and summary.message_count == 3
    assert "bag_1.mcap is not listed in metadata.yaml" in summary.unlisted_warning()
    assert f"s2l-bag recover {bag}" in summary.unlisted_warning()


@pytest.mark.parametrize("field,value", [("name", None), ("name", ""), ("type", 7)])
def test_a_topic_without_a_name_or_type_in_metadata_is_a_bag_read_error(tmp_path, field, value):
    """Found by the property tests: a topic named null made the callers' error messages fail
    to sort the topic names (TypeError) instead of refusing the bag."""
    bag = tmp_path / "bag"
    write_sample_bag(bag)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["topics_with_message_count"][0]["topic_metadata"][field] = value
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    with pytest.raises(BagReadError, match="both must be non-empty strings") as info:
        bag_summary(bag)
    assert "\n" not in str(info.value)


def test_qos_between_the_table_the_bag_and_rclpy():
    from s2l_common.topics import qos_profile

    for topic in [*TOPICS, "/diagnostics", "/clock"]:
        offered = offered_qos(topic)
        assert offered == [offered_from_profile(qos_profile(topic))]
        back = profile_from_offered(offered[0])
        assert (back.reliability, back.durability, back.depth) == \
            (qos_profile(topic).reliability, qos_profile(topic).durability, qos_profile(topic).depth)
    assert offered_qos("/not/in/the/table") == []
    assert qos_dict("best_effort", "volatile", 5)["liveliness"] == "automatic"


@pytest.mark.parametrize("name", ["bar60_m3", "bar60_p3"])
def test_committed_fixture_bags_still_read(name):
    """Bags recorded before this layer existed: definitions generated by rosbags, no comments."""
    bag = FIXTURES / name
    s = bag_summary(bag)
    assert s.topics["/s2l/bending/raw"].count > 100 and "/s2l/com/estimate" in s.topics
    events = [m for _, _, _, m in read_messages(bag, ["/s2l/trial/events"])]
    assert {e.kind for e in events} >= {SHAKE_END} and all(e.trial_id for e in events)
    assert s.topics["/s2l/trial/events"].qos[0]["durability"] == "transient_local"

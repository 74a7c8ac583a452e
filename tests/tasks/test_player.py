"""player as its own process republishing a bag made by `s2l-sim generate` over DDS: the same CDR
bytes (original stamps), the bag's timing scaled by the rate, topic filter, start offset, /clock."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from s2l_common import bags

pytestmark = pytest.mark.ros

BENDING, EVENTS, MARKERS = "/s2l/bending/raw", "/s2l/trial/events", "/s2l/camera/markers"


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory):
    from ros_harness import executable_path

    out = tmp_path_factory.mktemp("player") / "sim"
    subprocess.run([executable_path("s2l_drivers", "s2l-sim"), "generate", "--trials", "1", "--positions",
                    "coor1", "--mass", "60", "--no-progress", "--out", str(out)], check=True,
                   capture_output=True, timeout=120)
    return out


def bag_raw(path, topic):
    """(log time, raw CDR) of one topic of a bag, with rosbags."""
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, bytes(raw)) for _, t, raw in reader.messages(connections=conns)]


def same_bytes(received: list, recorded: list) -> bool:
    """Received raw messages are the recorded ones, byte for byte (up to trailing padding)."""
    if len(received) != len(recorded):
        return False
    for got, want in zip(received, recorded):
        pad = got[len(want):]
        if got[:len(want)] != want or len(pad) > 3 or pad.strip(b"\0"):
            return False
    return True


def collect_raw(ros, msg_type, topic):
    from s2l_common.topics import qos_profile

    got: list = []
    ros.node.create_subscription(msg_type, topic, lambda data: got.append((time.monotonic(), data)),
                                 qos_profile(topic), raw=True)
    return got


def finish(ros, proc, timeout=60):
    assert ros.spin_until(lambda: proc.poll() is not None, timeout), "player did not exit at the end"
    out = proc.stdout.read()
    assert proc.returncode == 0, out
    ros.spin_for(0.1)  # deliver what is already in this process's DDS queues
    return out


def test_replays_bytes_with_timing_and_clock(ros, sim_bag):
    from rosgraph_msgs.msg import Clock

    from s2l_msgs.msg import SensorBlock, TrialEvent

    rate = 2.0
    blocks = collect_raw(ros, SensorBlock, BENDING)
    events = collect_raw(ros, TrialEvent, EVENTS)
    clock = ros.collect(Clock, "/clock")
    proc = ros.launch("s2l_tasks", "player", bag=str(sim_bag), rate=rate,
                      wait_for_subscribers=[BENDING, EVENTS, "/clock"])
    finish(ros, proc)

    expected = bag_raw(sim_bag, BENDING)
    # unchanged bytes (the DDS layer may pad to 4 bytes), all of them
    assert same_bytes([data for _, data in blocks], [data for _, data in expected])
    assert same_bytes([data for _, data in events], [data for _, data in bag_raw(sim_bag, EVENTS)])
    # timing: the intervals of the bag divided by the rate (3.3 s of bag in ~1.65 s)
    bag_span = (expected[-1][0] - expected[0][0]) * 1e-9
    live_span = blocks[-1][0] - blocks[0][0]
    assert live_span == pytest.approx(bag_span / rate, abs=0.25)
    mid = len(blocks) // 2
    assert blocks[mid][0] - blocks[0][0] == pytest.approx((expected[mid][0] - expected[0][0]) * 1e-9 / rate, abs=0.25)
    # /clock follows the bag's log time
    ticks = [c.clock.sec * 10**9 + c.clock.nanosec for c in clock]
    assert len(ticks) > 50 and ticks == sorted(ticks)
    assert expected[0][0] - 10**9 <= ticks[0] and ticks[-1] <= expected[-1][0] + 10**9
    assert ticks[-1] >= expected[-1][0] - 10**8


def test_topic_filter_start_offset_and_fast_rate(ros, sim_bag):
    from s2l_msgs.msg import MarkerFrame, SensorBlock

    blocks = collect_raw(ros, SensorBlock, BENDING)
    markers = collect_raw(ros, MarkerFrame, MARKERS)
    proc = ros.launch("s2l_tasks", "player", bag=str(sim_bag), rate=0.0, start_offset_s=1.5,
                      topics=[BENDING], publish_clock=False, wait_for_subscribers=[BENDING])
    finish(ros, proc)
    expected = bag_raw(sim_bag, BENDING)
    from rosbags.highlevel import AnyReader

    with AnyReader([sim_bag]) as reader:
        start = reader.start_time  # the offset counts from the start of the bag (all topics)
    tail = [data for t, data in expected if t >= start + 1_500_000_000]
    assert 0 < len(tail) < len(expected)
    assert same_bytes([data for _, data in blocks], tail)
    assert markers == []  # filtered out (the player never created that publisher)
    assert ros.node.get_publishers_info_by_topic(MARKERS) == []


def test_replayed_messages_deserialize_with_original_stamps(ros, sim_bag):
    from s2l_msgs.msg import TrialEvent

    events = ros.collect(TrialEvent, EVENTS)
    proc = ros.launch("s2l_tasks", "player", bag=str(sim_bag), rate=0.0, topics=[EVENTS],
                      wait_for_subscribers=[EVENTS])
    finish(ros, proc)
    recorded = [m for _, _, _, m in bags.read_messages(sim_bag, [EVENTS])]
    assert [(e.trial_id, e.kind, e.label) for e in events] == [(m.trial_id, m.kind, m.label) for m in recorded]
    assert [(e.header.stamp.sec, e.header.stamp.nanosec) for e in events] == \
        [(m.header.stamp.sec, m.header.stamp.nanosec) for m in recorded]


def test_bad_bag_or_topic_refuses_to_start(ros, sim_bag, tmp_path):
    proc = ros.launch("s2l_tasks", "player", bag=str(tmp_path / "nope"))
    proc.wait(timeout=30)
    out = proc.stdout.read()
    assert proc.returncode == 2 and "metadata.yaml" in out, out
    proc = ros.launch("s2l_tasks", "player", bag=str(sim_bag), topics=["/s2l/not/there"])
    proc.wait(timeout=30)
    out = proc.stdout.read()
    assert proc.returncode == 2 and "/s2l/not/there" in out and BENDING in out, out


def test_warns_of_a_file_that_metadata_does_not_list(ros, tmp_path):
    """A recorder killed just after a split: the player plays the listed files and says which
    file it leaves out and how to include it."""
    from s2l_msgs.msg import TrialEvent
    from test_bagtool import killed_after_a_split

    events = ros.collect(TrialEvent, EVENTS)
    killed_after_a_split(tmp_path / "bag")
    proc = ros.launch("s2l_tasks", "player", bag=str(tmp_path / "bag"), rate=0.0, publish_clock=False,
                      wait_for_subscribers=[EVENTS])
    out = finish(ros, proc)
    assert ros.spin_until(lambda: len(events) >= 40, timeout=10)
    assert [e.trial_id for e in events] == [f"t{i}" for i in range(40)]   # bag_0 and bag_1
    warning = [line for line in out.splitlines() if "WARN" in line and "bag_2.mcap" in line]
    assert warning and "s2l-bag recover" in warning[0], out


def test_a_damaged_chunk_stops_the_player_with_a_one_line_error(ros, tmp_path):
    from s2l_msgs.msg import TrialEvent

    bag = tmp_path / "bag"
    with bags.BagWriter(bag) as w:
        for i in range(5):
            event = bags.make_msg("s2l_msgs/msg/TrialEvent", header=bags.header(10**18 + i), trial_id=f"t{i}",
                                  kind=0, container="bar", payload_mass_g=60.0, label="+3", detail="")
            w.write(EVENTS, event, 10**18 + i * 10**6)
    data = bytearray((bag / "bag_0.mcap").read_bytes())
    data[len(data) // 4] ^= 0xFF                    # inside the only chunk: its CRC fails
    (bag / "bag_0.mcap").write_bytes(bytes(data))
    ros.collect(TrialEvent, EVENTS)
    proc = ros.launch("s2l_tasks", "player", bag=str(bag), rate=0.0, publish_clock=False,
                      wait_for_subscribers=[EVENTS])
    proc.wait(timeout=60)    # discovery needs no spinning here; the harness would raise on the exit
    out = proc.stdout.read()
    assert proc.returncode == 1, out
    assert "Traceback" not in out and f"cannot read bag {bag}" in out, out


def test_message_types_come_only_from_the_interface_packages_the_project_depends_on():
    """INTERFACE_PACKAGES is exactly s2l_msgs and the interface packages the package.xml files
    declare; every type of the topic table resolves; other names are refused with the reason."""
    from s2l_common.topics import CLOCK, DIAGNOSTICS, TOPICS
    from s2l_tasks.playback import INTERFACE_PACKAGES, MessageTypeError, message_class

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "foundation"))
    from import_graph import PYTHON_PACKAGES, declared_dependencies

    declared = {dep for pkg in [*PYTHON_PACKAGES, "s2l_msgs"] for dep in declared_dependencies(pkg)
                if dep.endswith(("_msgs", "_srvs", "_interfaces"))}
    assert INTERFACE_PACKAGES == declared | {"s2l_msgs"}
    for t in [*TOPICS.values(), DIAGNOSTICS, CLOCK]:
        assert message_class(t.type).__name__ == t.type.split("/")[-1]
    assert message_class("s2l_msgs/action/Regrasp_FeedbackMessage").__name__ == "Regrasp_FeedbackMessage"
    for bad, why in [("os/msg/Thing", "package os is not one"), ("s2l_msgs/srv/LoadReadout", "kind 'srv'"),
                     ("s2l_msgs/msg/__class__", "not a ROS message type name"), ("s2l_msgs/msg/Nope", "not installed"),
                     ("s2l_msgs/msg/SensorBlock/x", "not a ROS message type name")]:
        with pytest.raises(MessageTypeError, match=why):
            message_class(bad)


def test_a_bag_type_outside_the_interface_packages_is_refused_not_imported(ros, tmp_path, monkeypatch):
    """The player imported the module a bag's type string names ({pkg}.{kind}): a bag naming an
    importable package ran its code. Now it refuses to start with the reason, nothing imported."""
    import struct

    from s2l_common.bags.metadata import TopicInfo, bag_information, write_metadata
    from s2l_common.bags.writing import McapFile

    site = tmp_path / "site"
    (site / "s2l_probe_msgs").mkdir(parents=True)
    (site / "s2l_probe_msgs" / "__init__.py").write_text("")
    marker = tmp_path / "imported"
    (site / "s2l_probe_msgs" / "msg.py").write_text(f"open({str(marker)!r}, 'w').close()\n\n\nclass Thing:\n"
                                                    "    pass\n")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    bag = tmp_path / "bag"
    bag.mkdir()
    topic = TopicInfo("/probe", "s2l_probe_msgs/msg/Thing", [], "int32 x\n", "")
    f = McapFile(bag / "bag_0.mcap")
    f.write(topic, 10**18, b"\x00\x01\x00\x00" + struct.pack("<i", 7))   # CDR of x = 7
    summary = f.close(bag_information([f.summary], {topic.name: topic}))
    write_metadata(bag, [summary], {topic.name: topic})
    assert [m.x for _, _, _, m in bags.read_messages(bag)] == [7]        # a readable bag

    proc = ros.launch("s2l_tasks", "player", bag=str(bag))
    proc.wait(timeout=30)
    out = proc.stdout.read()
    assert proc.returncode == 2, out
    assert "cannot publish /probe" in out and "package s2l_probe_msgs is not one" in out, out
    assert "Traceback" not in out and not marker.exists(), out

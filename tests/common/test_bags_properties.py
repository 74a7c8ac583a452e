"""Properties of the bag read layer (s2l_common.bags) and of the trial extraction on top of it
(s2l_inference.offline.load_trials, what s2l-train runs) at their input boundary: a valid bag
whose metadata.yaml was edited field by field or damaged byte by byte, or whose .mcap file was
truncated or damaged.

The read layer either reads the bag (index and every message) or raises BagReadError with a
one-line message; load_trials either extracts trials or raises an S2LError in one line. Never
another exception: that would be a traceback in s2l-train, s2l-bag or the player.
"""
from __future__ import annotations

import shutil

import numpy as np
import pytest
from hypothesis import example, given, strategies as st

from mutations import byte_edits, damage, edited_document, examples, one_line
from s2l_common import bags
from s2l_common.bags import reading
from s2l_common.bags.metadata import METADATA_FILE, dump_yaml, load_yaml
from s2l_common.bags.reading import BagReadError, bag_summary, read_messages
from s2l_common.contract import TRIAL_EVENT_KINDS
from s2l_inference.core import S2LError
from s2l_inference.offline.bag_trials import load_trials

T0 = 1_800_000_000_000_000_000
FS, BLOCK, CHANNELS = 1000, 20, ["g0", "g1", "g2"]

#: r13b's bag layer turns every failure while a bag is read into BagReadError; until it is
#: merged, the properties that damage a bag find the failures it fixes (TypeError from a
#: metadata.yaml that does not add up, rosbags' errors from a damaged chunk).
R13B_MERGED = hasattr(reading, "unlisted_files")
R13B = pytest.mark.xfail(not R13B_MERGED, strict=False,
                         reason="fixed by branch r13b (bag layer: every read failure is one BagReadError)")


def write_bag(path):
    """Two labelled 1 s trials: TrialEvents and 20-sample SensorBlocks of three gauges."""
    rng = np.random.default_rng(3)
    n = 2 * FS
    data = (rng.normal(size=(n, len(CHANNELS))) * 0.1).astype(np.float32)
    msgs = []
    for k, label in enumerate(["coor1", "coor2"]):
        start = T0 + k * 1_000_000_000 + 100_000_000
        for kind, t in (("SHAKE_START", start), ("SHAKE_END", start + 100_000_000),
                        ("WINDOW_END", start + 800_000_000)):
            msgs.append((t, "/s2l/trial/events", bags.make_msg(
                "s2l_msgs/msg/TrialEvent", header=bags.header(t), trial_id=f"T-{k}", kind=TRIAL_EVENT_KINDS[kind],
                container="cross", payload_mass_g=100.0, label=label, detail="")))
    for first in range(0, n, BLOCK):
        t = T0 + first * 1_000_000
        msgs.append((t + BLOCK * 1_000_000, "/s2l/bending/raw", bags.make_msg(
            "s2l_msgs/msg/SensorBlock", header=bags.header(t, "daq"), channel_names=CHANNELS,
            sample_rate_hz=float(FS), first_sample_index=first, num_samples=BLOCK,
            data=data[first:first + BLOCK].reshape(-1), unit="V")))
    with bags.BagWriter(path) as w:
        for t, topic, m in sorted(msgs, key=lambda x: x[0]):
            w.write(topic, m, t)
    return path


class Bag:
    def __init__(self, path):
        self.path = path
        self.metadata = load_yaml((path / METADATA_FILE).read_text())
        self.mcap = next(path.glob("*.mcap"))
        self.mcap_bytes = self.mcap.read_bytes()

    def __repr__(self) -> str:      # hypothesis prints the fixture with a failing example
        return f"<bag {self.path}>"


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return Bag(write_bag(tmp_path_factory.mktemp("valid") / "bag"))


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return tmp_path_factory.mktemp("damaged")


def _copy(bag, scratch):
    dst = scratch / "bag"
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(bag.path, dst)
    return dst


def read_or_refuse(path):
    """The bag's index and messages, or None after a one-line BagReadError; then load_trials
    either extracts trials or refuses the bag with a one-line S2LError."""
    try:
        summary = bag_summary(path)
        messages = list(read_messages(path))
    except BagReadError as exc:
        assert one_line(str(exc)), f"a message of more than one line: {exc!r}"
        summary = None
    else:
        assert summary.message_count >= 0 and isinstance(messages, list)
    for skip_bad in (False, True):
        try:
            load_trials([path], window_s=0.5, skip_bad=skip_bad)
        except S2LError as exc:
            assert one_line(str(exc)), f"a message of more than one line: {exc!r}"
    return summary


def test_the_valid_bag_is_read(bag, scratch):
    """The bag the properties damage is valid to begin with (so the properties can fail)."""
    path = _copy(bag, scratch)
    s = read_or_refuse(path)
    assert s is not None and s.topics["/s2l/bending/raw"].count == 100
    ex = load_trials([path], window_s=0.5)
    assert ex.trial_ids == ["T-0", "T-1"] and ex.labels == ["coor1", "coor2"]


@R13B
@examples(60, shrink=R13B_MERGED)
@given(data=st.data())
@example(data=None).via("found: a message count that is a string (TypeError in bag_summary)")
def test_edited_metadata_yaml_is_read_or_refused_in_one_line(bag, scratch, data):
    path = _copy(bag, scratch)
    if data is None:
        doc = load_yaml(dump_yaml(bag.metadata))
        doc["rosbag2_bagfile_information"]["topics_with_message_count"][0]["message_count"] = "many"
    else:
        doc = data.draw(edited_document(bag.metadata))
    try:
        text = dump_yaml(doc)
    except Exception:   # a document YAML cannot represent is no file
        return
    (path / METADATA_FILE).write_text(text)
    read_or_refuse(path)


@R13B
@examples(40, shrink=R13B_MERGED)
@given(edits=byte_edits)
def test_damaged_metadata_yaml_is_read_or_refused_in_one_line(bag, scratch, edits):
    path = _copy(bag, scratch)
    (path / METADATA_FILE).write_bytes(damage((bag.path / METADATA_FILE).read_bytes(), edits))
    read_or_refuse(path)


@R13B
@examples(60, shrink=R13B_MERGED)
@given(edits=byte_edits)
@example(edits=[("truncate", 0.5, 0, b"x")]).via("found: a truncated .mcap (rosbags' error while reading)")
def test_damaged_mcap_is_read_or_refused_in_one_line(bag, scratch, edits):
    path = _copy(bag, scratch)
    (path / bag.mcap.name).write_bytes(damage(bag.mcap_bytes, edits))
    read_or_refuse(path)


def test_a_yaml_error_in_metadata_yaml_is_one_line(bag, scratch):
    """Found by the metadata.yaml property (with r13b's bag layer too): the reason quoted from
    the YAML parser spanned five lines, and so did s2l-train's and s2l-bag's error."""
    path = _copy(bag, scratch)
    meta = path / METADATA_FILE
    meta.write_bytes(damage(meta.read_bytes(), [("truncate", 0.75, 0, b"\x00"), ("flip", 0.875, 0, b"\x00")]))
    with pytest.raises(BagReadError) as e:
        bag_summary(path)
    assert one_line(str(e.value)) and "Could not load YAML" in str(e.value), str(e.value)

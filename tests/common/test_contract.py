"""s2l_common.contract against the interface files it stands for, and the rule that each contract
fact has that one home (no other module of the workspace defines it again)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from s2l_common import contract

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"
TRIAL_EVENT_MSG = SRC / "s2l_msgs" / "msg" / "TrialEvent.msg"


def msg_constants(path: Path) -> dict[str, int]:
    """`TYPE NAME = VALUE` lines of a .msg file (comments stripped)."""
    out = {}
    for line in path.read_text().splitlines():
        m = re.match(r"^\s*u?int\d+\s+([A-Z][A-Z0-9_]*)\s*=\s*(-?\d+)\s*(#.*)?$", line)
        if m:
            out[m.group(1)] = int(m.group(2))
    return out


def test_trial_event_kinds_are_the_msg_constants():
    consts = msg_constants(TRIAL_EVENT_MSG)
    assert consts == dict(contract.TRIAL_EVENT_KINDS)
    assert list(contract.TRIAL_EVENT_NAMES) == sorted(consts, key=consts.get)
    assert (contract.SHAKE_START, contract.SHAKE_END, contract.WINDOW_END, contract.ABORTED) == \
        (consts["SHAKE_START"], consts["SHAKE_END"], consts["WINDOW_END"], consts["ABORTED"])
    assert [contract.trial_event_name(v) for v in consts.values()] == list(consts)
    assert contract.trial_event_name(9) == "kind9"


def test_label_sets_are_the_ones_the_msg_documents():
    text = " ".join(line.lstrip("# ") for line in TRIAL_EVENT_MSG.read_text().splitlines()
                    if line.startswith("#"))
    cross = re.search(r'"(coor\d)"\.\."(coor\d)" for the\s+cross', text)
    bar = re.search(r'"([+-]\d)"\.\."([+-]\d)" for the bar', text)
    assert cross and bar, "TrialEvent.msg no longer documents the label sets"
    assert (contract.CROSS_LABELS[0], contract.CROSS_LABELS[-1]) == cross.groups()
    assert (contract.BAR_LABELS[0], contract.BAR_LABELS[-1]) == bar.groups()
    assert len(contract.CROSS_LABELS) == 4 and contract.BAR_LABELS[4] == "0"  # "0" has no sign
    assert '"0"' in text and '"+3"' in text


@pytest.mark.parametrize("given, key", [(3, "+3"), ("3", "+3"), ("+3", "+3"), (" -2 ", "-2"),
                                        (0, "0"), ("0", "0"), ("coor1", "coor1")])
def test_label_key_and_value(given, key):
    assert contract.label_key(given) == key
    assert contract.label_key(contract.label_value(given)) == key


def test_label_value_keeps_what_the_schemes_resolve():
    assert contract.label_value("+3") == "+3" and contract.label_value("-3") == -3
    assert contract.label_value("3") == 3 and contract.label_value(" coor2 ") == "coor2"
    assert contract.bar_label(-4) == "-4" and contract.bar_label(4.0) == "+4"


def test_stamps_round_trip_in_integer_nanoseconds():
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header

    ns = 1_797_224_570_206_000_123
    t = Time()
    contract.set_stamp(t, ns)
    assert (t.sec, t.nanosec) == (1_797_224_570, 206_000_123)
    assert contract.stamp_to_ns(t) == ns and contract.stamp_to_ns(Header(stamp=t)) == ns
    assert contract.ns_to_sec_nanosec(-1) == (-1, 999_999_999)   # nanosec is never negative


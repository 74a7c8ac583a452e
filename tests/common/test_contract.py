"""s2l_common.contract and s2l_common.labels against the interface files they stand for, and the
rule that each contract fact has that one home (no other module of the workspace defines it
again)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from s2l_common import contract, labels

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
    assert (labels.CROSS_LABELS[0], labels.CROSS_LABELS[-1]) == cross.groups()
    assert (labels.BAR_LABELS[0], labels.BAR_LABELS[-1]) == bar.groups()
    assert len(labels.CROSS_LABELS) == 4 and labels.BAR_LABELS[4] == "0"  # "0" has no sign
    assert '"0"' in text and '"+3"' in text


@pytest.mark.parametrize("given, key", [(3, "+3"), ("3", "+3"), ("+3", "+3"), (" -2 ", "-2"),
                                        (0, "0"), ("0", "0"), ("coor1", "coor1")])
def test_label_key_and_value(given, key):
    assert labels.label_key(given) == key
    assert labels.label_key(labels.label_value(given)) == key


def test_labels_are_plain_python_so_the_core_needs_no_interfaces():
    """The readout core builds its schemes on s2l_common.labels and imports with numpy, scipy
    and PyYAML alone (docs/readout.md): no interfaces, no rclpy."""
    code = ("import sys, s2l_inference.core; "
            "print(sorted(m for m in ('s2l_msgs', 'rclpy', 'rosbags') if m in sys.modules))")
    env = {"PATH": os.environ.get("PATH", ""), "HOME": os.environ.get("HOME", "/tmp"),
           "PYTHONPATH": os.pathsep.join(str(SRC / p) for p in ("s2l_inference", "s2l_common"))}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_label_value_keeps_what_the_schemes_resolve():
    assert labels.label_value("+3") == "+3" and labels.label_value("-3") == -3
    assert labels.label_value("3") == 3 and labels.label_value(" coor2 ") == "coor2"
    assert labels.bar_label(-4) == "-4" and labels.bar_label(4.0) == "+4"


def test_stamps_round_trip_in_integer_nanoseconds():
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header

    ns = 1_797_224_570_206_000_123
    t = Time()
    contract.set_stamp(t, ns)
    assert (t.sec, t.nanosec) == (1_797_224_570, 206_000_123)
    assert contract.stamp_to_ns(t) == ns and contract.stamp_to_ns(Header(stamp=t)) == ns
    assert contract.ns_to_sec_nanosec(-1) == (-1, 999_999_999)   # nanosec is never negative


def test_no_module_defines_a_contract_fact_again():
    """The kinds and the tolerance are assigned in contract.py only, the label tables in labels.py."""
    names = r"(SHAKE_START|SHAKE_END|WINDOW_END|ABORTED|STAMP_TOLERANCE_NS|TRIAL_EVENT_KINDS|" \
            r"EVENT_KINDS|CROSS_LABELS|BAR_LABELS)"
    pattern = re.compile(rf"^\s*(?:[A-Z_]+\s*,\s*)*{names}\s*(?:,\s*[A-Z_]+\s*)*=(?!=)", re.M)
    common = SRC / "s2l_common" / "s2l_common"
    allowed = {common / "contract.py", common / "labels.py"}
    offenders = [f"{p.relative_to(SRC)}:{m.group(0).strip()}" for p in SRC.rglob("*.py")
                 if p not in allowed and "build" not in p.parts
                 for m in pattern.finditer(p.read_text())]
    assert offenders == []

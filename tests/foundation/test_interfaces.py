"""Every s2l_msgs interface imports and round-trips through rclpy's CDR serialization.

The list of interfaces is read from the package's source files, so an interface added later is
covered without touching this test.
"""
from __future__ import annotations

import importlib
import math
import pathlib

import pytest

rclpy_serialization = pytest.importorskip("rclpy.serialization", reason="run with `make test`")
from msgfill import fill_message  # noqa: E402  (tests/foundation/msgfill.py)

SRC = pathlib.Path(__file__).resolve().parents[2] / "ros2_ws" / "src" / "s2l_msgs"


def _interfaces():
    for kind, suffix in (("msg", ".msg"), ("srv", ".srv"), ("action", ".action")):
        for path in sorted((SRC / kind).glob("*" + suffix)):
            yield kind, path.stem


def _concrete_types(kind: str, name: str):
    module = importlib.import_module(f"s2l_msgs.{kind}")
    iface = getattr(module, name)
    if kind == "msg":
        return [iface]
    if kind == "srv":
        return [iface.Request, iface.Response]
    return [iface.Goal, iface.Result, iface.Feedback]


@pytest.mark.parametrize("kind,name", list(_interfaces()), ids=lambda v: str(v))
def test_roundtrip(kind, name):
    for msg_type in _concrete_types(kind, name):
        msg = msg_type()
        fill_message(msg, seed=len(name))
        data = rclpy_serialization.serialize_message(msg)
        back = rclpy_serialization.deserialize_message(data, msg_type)
        assert back == msg, f"{msg_type.__name__} did not survive serialization"
        assert isinstance(data, bytes) and len(data) > 4


def test_all_source_interfaces_found():
    names = {n for _, n in _interfaces()}
    # The contract of the foundation issue; a removal must be deliberate.
    assert {"SensorBlock", "MarkerFrame", "TrialEvent", "ComEstimate", "TaskState",
            "LoadReadout", "Regrasp", "CollectTrials"} <= names


def test_trial_event_constants_distinct():
    from s2l_msgs.msg import TrialEvent

    kinds = [TrialEvent.SHAKE_START, TrialEvent.SHAKE_END, TrialEvent.WINDOW_END, TrialEvent.ABORTED]
    assert len(set(kinds)) == 4


def test_sensor_block_layout_is_sample_major():
    """The documented layout: data[s * C + c]. A reader reshapes to (num_samples, C)."""
    import numpy as np

    from s2l_msgs.msg import SensorBlock

    x = np.arange(20 * 3, dtype=np.float32).reshape(20, 3)
    msg = SensorBlock(channel_names=["a", "b", "c"], sample_rate_hz=1000.0, num_samples=20,
                      first_sample_index=40, data=x.ravel().tolist(), unit="V")
    back = rclpy_serialization.deserialize_message(
        rclpy_serialization.serialize_message(msg), SensorBlock)
    got = np.asarray(back.data, dtype=np.float32).reshape(back.num_samples, len(back.channel_names))
    np.testing.assert_array_equal(got, x)
    assert back.first_sample_index == 40 and not math.isnan(back.sample_rate_hz)

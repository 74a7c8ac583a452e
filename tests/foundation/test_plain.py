"""s2l_common.plain: numpy results as plain YAML data and strict JSON."""
from __future__ import annotations

import json

import numpy as np
import yaml

from s2l_common.plain import flow_yaml, jsonable, message_plain, plain


def test_plain_gives_python_values_yaml_writes_plainly():
    x = {"a": np.float64(1.5), "b": (np.int64(2), np.bool_(True)), "c": np.arange(3), "d": "text",
         "e": float("nan")}
    out = plain(x)
    assert out["b"] == [2, True] and out["c"] == [0, 1, 2] and out["d"] == "text"
    assert type(out["a"]) is float and type(out["b"][0]) is int and type(out["b"][1]) is bool
    assert np.isnan(out["e"])                                   # YAML has .nan; kept
    assert "!!python" not in yaml.safe_dump(out)


def test_jsonable_is_strict_json():
    x = {1: np.float32(0.25), "nan": [np.nan, float("inf")], "arr": np.array([[1, 2]]), "ok": np.bool_(False)}
    out = jsonable(x)
    assert out == {"1": 0.25, "nan": [None, None], "arr": [[1, 2]], "ok": False}
    json.dumps(out, allow_nan=False)


def test_messages_as_plain_data_and_one_line_of_flow_yaml():
    """rclpy and rosbags messages alike: fields in order, nested messages and arrays as plain data;
    flow_yaml is one line that YAML reads back (what GoalEvent carries)."""
    import math

    from s2l_common import bags
    from s2l_msgs.action import CollectTrials
    from s2l_msgs.msg import ComEstimate

    goal = CollectTrials.Goal(count=2, container="bar", payload_mass_g=60.0, label="+3")
    assert message_plain(goal) == {"count": 2, "container": "bar", "payload_mass_g": 60.0, "label": "+3"}
    text = flow_yaml(message_plain(goal))
    assert "\n" not in text and yaml.safe_load(text) == message_plain(goal)
    est = ComEstimate(trial_id="t1", output=[0.5, -1.0], offset=float("nan"))
    est.header.stamp.sec = 7
    got = message_plain(est)
    assert got["header"] == {"stamp": {"sec": 7, "nanosec": 0}, "frame_id": ""}
    assert got["output"] == [0.5, -1.0] and type(got["output"][0]) is float
    assert math.isnan(yaml.safe_load(flow_yaml(got))["offset"])
    block = bags.make_msg("s2l_msgs/msg/SensorBlock", header=bags.header(5, "arm_base"), channel_names=["a"],
                          sample_rate_hz=1000.0, first_sample_index=0, num_samples=2,
                          data=np.array([1, 2], np.float32), unit="V")
    assert message_plain(block)["data"] == [1.0, 2.0] and message_plain(block)["header"]["frame_id"] == "arm_base"
    assert "__msgtype__" not in flow_yaml(message_plain(block))

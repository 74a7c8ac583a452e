"""s2l_viz as its own process (the real executable) with a Foxglove WebSocket client: the camera
image forwarded as published, the tracked markers as an ImageMarker of the visible ones, a
ComEstimate as the decision; bad parameters refuse to start; the shipped layout is the generated
one and reads only topics that are served."""
from __future__ import annotations

import json
import socket
from pathlib import Path

import numpy as np
import pytest

from foxglove_client import FoxgloveClient
from s2l_common.bags import deserialize

pytestmark = pytest.mark.ros
LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "s2l_layout.json"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_image_markers_and_decision_reach_a_foxglove_client(ros):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Image

    from s2l_msgs.msg import ComEstimate, MarkerFrame

    port = free_port()
    proc = ros.launch("s2l_tasks", "s2l_viz", port=port, image_rate_hz=100.0)
    wanted = {"/s2l/camera/image_raw", "/s2l/camera/marker_points", "/s2l/viz/decision"}
    fox = FoxgloveClient(f"ws://127.0.0.1:{port}", lambda t: t in wanted).start()
    try:
        assert fox.wait(lambda: wanted <= fox.topics(), 30), fox.topics()
        images, markers, estimates = (ros.publisher(Image, "/s2l/camera/image_raw"),
                                      ros.publisher(MarkerFrame, "/s2l/camera/markers"),
                                      ros.publisher(ComEstimate, "/s2l/com/estimate"))
        assert ros.spin_until(lambda: all(p.get_subscription_count() for p in (images, markers, estimates)), 30)
        img = Image(height=2, width=3, encoding="rgb8", step=9, data=list(range(18)))
        img.header.frame_id = "camera_optical"
        frame = MarkerFrame(frame_index=4, marker_ids=["m00", "m01", "m02"], xy=[10.0, 20.0, 30.0, 40.0, 50.0, 60.0],
                            visible=[True, False, True])
        frame.header.stamp.sec, frame.header.frame_id = 17, "camera_optical"
        est = ComEstimate(trial_id="t1", model_id="m", status="ok", label="+3", output=[2.6, 0.0], offset=2.6,
                          target_labels=["-3", "+3", "+4"], target_distances=[5.6, 0.4, 1.4], margin=1.0,
                          confidence=0.95, prediction_level=0.9, prediction_set=["+3"], ood_score=1.5,
                          ood_threshold=1.3, window_s=2.0, provisional=True)   # flagged, answered (warn)
        # until each arrives (the image stream is best effort)
        def arrived():
            if not fox.got("/s2l/camera/image_raw"):
                images.publish(img)
                markers.publish(frame)
            return fox.got("/s2l/camera/image_raw") and fox.got("/s2l/camera/marker_points")
        estimates.publish(est)
        def mine():   # this test's estimate: another test's latched ComEstimate may arrive too
            return [d for d in (json.loads(m) for _t, m in fox.got("/s2l/viz/decision")) if d["trial_id"] == "t1"]
        assert ros.spin_until(lambda: arrived() and mine(), 30)
        got = deserialize_message(fox.got("/s2l/camera/image_raw")[0][1], Image)   # forwarded as published
        assert (got.width, got.height, got.encoding, list(got.data), got.header.frame_id) == \
            (3, 2, "rgb8", list(range(18)), "camera_optical")
        mk = deserialize(fox.got("/s2l/camera/marker_points")[0][1], "visualization_msgs/msg/ImageMarker")
        assert [(p.x, p.y) for p in mk.points] == [(10.0, 20.0), (50.0, 60.0)]   # the visible ones
        assert (mk.header.stamp.sec, mk.header.frame_id, mk.type) == (17, "camera_optical", 4)
        d = mine()[0]
        assert d["label"] == "+3" and abs(d["y_bar"] - 2.6) < 1e-6 and abs(d["margin"] - 1.0) < 1e-6
        assert [(t["cell"], t["decoded"]) for t in d["targets"]] == [(-3.0, False), (3.0, True), (4.0, False)]
        assert np.allclose([t["distance"] for t in d["targets"]], [5.6, 0.4, 1.4], atol=1e-5)
        assert d["prediction_set"] == ["+3"] and abs(d["confidence"] - 0.95) < 1e-6 and d["ood"] is True
        assert d["provisional"] is True and d["window_s"] == 2.0
    finally:
        fox.close()
    out = ros.stop(proc)
    assert proc.returncode == 0, out


@pytest.mark.parametrize("params,words", [
    ({"port": 70000}, "port"),
    ({"host": "not a host!"}, "host"),
    ({"gauge_rate_hz": 0.0}, "gauge_rate_hz"),
    ({"gauge_channels": "ai0,9bad"}, "gauge_channels"),
])
def test_bad_parameters_refuse_to_start(ros, params, words):
    proc = ros.launch("s2l_tasks", "s2l_viz", **params)
    proc.wait(timeout=60)
    out = proc.stdout.read()
    assert proc.returncode == 2 and words in out and "cannot start" in out, out


def test_a_taken_port_is_refused_with_the_fix(ros):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        proc = ros.launch("s2l_tasks", "s2l_viz", port=s.getsockname()[1])
        proc.wait(timeout=60)
    out = proc.stdout.read()
    assert proc.returncode == 2 and "-p port:=N" in out and "viz_port:=N" in out, out


def layout_topics(node) -> set:
    """Every topic a layout's panels read (the part of each path before the first '.')."""
    found = set()
    if isinstance(node, dict):
        for k, v in node.items():
            if k in ("value", "xValuePath", "topicPath", "imageTopic", "topicToRender") and isinstance(v, str):
                found.add(v.split(".")[0])
            elif k == "annotations":
                found |= set(v)
            found |= layout_topics(v)
    elif isinstance(node, list):
        for v in node:
            found |= layout_topics(v)
    return found


def test_shipped_layout_is_generated_and_reads_served_topics():
    from s2l_common.topics import DIAGNOSTICS, TOPICS
    from s2l_tasks.viz import DECISION_TOPIC, DEFAULT_CHANNELS, MARKER_POINTS_TOPIC
    from s2l_tasks.viz_layout import layout_json

    assert LAYOUT.read_text() == layout_json(), "regenerate: python -m s2l_tasks.viz_layout --out ..."
    served = set(TOPICS) | {DIAGNOSTICS.name, DECISION_TOPIC, MARKER_POINTS_TOPIC} | {
        f"/s2l/bending/ch/{c}" for c in DEFAULT_CHANNELS}
    used = layout_topics(json.loads(LAYOUT.read_text()))
    assert used and used <= served, used - served
    assert {f"/s2l/bending/ch/{c}" for c in DEFAULT_CHANNELS} <= used      # every gauge is plotted
    from s2l_drivers.sim.params import SimParams
    assert list(DEFAULT_CHANNELS) == SimParams.default("bending").gauge_channel_names()

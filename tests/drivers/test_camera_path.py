"""The simulated rig's live camera path: rig_sim with track_markers tracks every rendered frame in
its own process and publishes camera/markers, over real DDS to this process; no frame_index is
missing, while the images are subscribed too (as the graph's recorder and s2l_viz do). Skipped,
with the reason, when offscreen rendering is unavailable."""
from __future__ import annotations

import numpy as np
import pytest

from s2l_drivers.sim.sensors import rendering_available

RENDER_OK, RENDER_WHY = rendering_available()
needs_render = pytest.mark.skipif(not RENDER_OK, reason=f"offscreen rendering unavailable: {RENDER_WHY}")
pytestmark = pytest.mark.ros

NS = 1_000_000_000


def ns(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


@needs_render
def test_every_rendered_frame_reaches_camera_markers_in_order(ros, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Image

    from s2l_common.topics import qos_profile
    from s2l_msgs.msg import MarkerFrame

    frames, delays = [], []

    def on_frame(msg, info):
        frames.append(msg)
        delays.append((info["received_timestamp"] - info["source_timestamp"]) / 1e6)
    ros.node.create_subscription(MarkerFrame, "/s2l/camera/markers", on_frame, qos_profile("/s2l/camera/markers"))
    images = []
    ros.node.create_subscription(Image, "/s2l/camera/image_raw", images.append,
                                 qos_profile("/s2l/camera/image_raw"), raw=True)
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    sim = ros.launch("s2l_drivers", "rig_sim", arm="camera", container="cross", payload_position="coor1",
                     payload_mass_g=100.0, render="on", track_markers=True, rate_factor=1.0,
                     maestro_port=str(tmp_path / "maestro"))
    # a few seconds after the first frame: about 150 frames at 30 Hz
    assert ros.spin_until(lambda: len(frames) > 1 and ns(frames[-1].header.stamp) - ns(frames[0].header.stamp)
                          >= 5 * NS, timeout=90), (len(frames), ros.stop(sim))
    assert ros.spin_until(lambda: any(s.name == "rig_sim: simulation" for d in diags for s in d.status), timeout=10)
    publishers = ros.node.count_publishers("/s2l/camera/markers")
    out = ros.stop(sim)
    assert sim.returncode == 0, out

    # every frame from the first received to the last, once and in order: the sim's frame index
    fi = np.array([m.frame_index for m in frames])
    assert np.all(np.diff(fi) == 1), np.unique(np.diff(fi), return_counts=True)
    assert publishers == 1
    # the stamps are the frames' exposures on the camera's 30 Hz grid of the 1 ms sim clock
    grid = np.floor(fi * 1000.0 / 30.0 + 0.5).astype(np.int64) * 1_000_000
    stamps = np.array([ns(m.header.stamp) for m in frames], np.int64)
    np.testing.assert_array_equal(stamps - stamps[0], grid - grid[0])
    last = frames[-1]
    assert last.header.frame_id == "camera_optical"
    assert last.marker_ids == [f"m{i:02d}" for i in range(19)] and len(last.xy) == 38
    # tracked, not guessed: after the tracker's reference frame nearly every marker is seen
    seen = np.array([np.mean(m.visible) for m in frames if any(m.visible)])
    assert len(seen) >= 100 and np.mean(seen) > 0.95, (len(seen), np.mean(seen) if len(seen) else None)
    # images crossed too; and the reliable markers were not held back by them (with Fast DDS's
    # default 512 KiB shared-memory segment the images went over UDP and markers waited for
    # the 3 s heartbeat's repair: s2l_common.dds)
    assert len(images) > 30
    assert np.percentile(delays, 95) < 500.0, np.percentile(delays, [50, 95, 100])
    status = [s for d in diags for s in d.status if s.name == "rig_sim: simulation"][-1]
    values = {kv.key: kv.value for kv in status.values}
    assert values["markers"] == "tracked" and values["other_marker_publishers"] == "0", values


@pytest.mark.parametrize("params, named", [
    ({"track_markers": True, "bypass_tracker": True}, "bypass_tracker"),
    ({"track_markers": True, "render": "off"}, "render"),
])
def test_track_markers_refuses_what_cannot_work_naming_it(ros, tmp_path, params, named):
    proc = ros.launch("s2l_drivers", "rig_sim", maestro_port=str(tmp_path / "maestro"), **params)
    proc.wait(timeout=60)
    out = proc.stdout.read()
    assert proc.returncode == 2, out
    assert "track_markers" in out and named in out and "allowed" in out, out

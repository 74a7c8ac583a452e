"""camera_tracker on rendered sim frames: a video file written with cv2.VideoWriter, and rendered
images over DDS from rig_sim (compared with rig_sim's projected truth, published under another
name). Skipped, with the reason, when offscreen rendering is unavailable."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from s2l_drivers.sim.sensors import rendering_available
from s2l_drivers.sim.stepper import rendered_shake_clip
from s2l_drivers.tracker import tracking_errors

RENDER_OK, RENDER_WHY = rendering_available()
needs_render = pytest.mark.skipif(not RENDER_OK, reason=f"offscreen rendering unavailable: {RENDER_WHY}")


@needs_render
@pytest.mark.ros
def test_camera_tracker_on_a_video_file_of_rendered_frames(ros, tmp_path):
    from s2l_msgs.msg import MarkerFrame

    frames = rendered_shake_clip()
    path = tmp_path / "rendered.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
    assert writer.isOpened()
    for f in frames:
        writer.write(cv2.cvtColor(f.image, cv2.COLOR_RGB2BGR))
    writer.release()

    got = ros.collect(MarkerFrame, "/s2l/camera/markers")
    proc = ros.launch("s2l_drivers", "camera_tracker", source=str(path), realtime=False, wait_for_subscriber=True)
    assert ros.spin_until(lambda: len(got) == len(frames), timeout=60), (len(got), ros.stop(proc))
    assert [m.frame_index for m in got] == list(range(len(frames)))
    tracked = np.array([np.asarray(m.xy, float).reshape(-1, 2) for m in got])
    truth = np.array([f.xy.reshape(-1, 2) for f in frames], float)
    err = tracking_errors(tracked, truth)
    # MJPEG compression blurs the blobs a little: still nearly every marker within 3 px
    assert np.mean(err <= 3.0) >= 0.97, np.percentile(err, [50, 90, 99])
    assert np.median(err) < 1.5


@needs_render
@pytest.mark.ros
def test_camera_tracker_on_rendered_images_over_dds(ros, tmp_path):
    from s2l_common.topics import qos_profile
    from s2l_msgs.msg import MarkerFrame

    tracked = ros.collect(MarkerFrame, "/s2l/camera/markers")
    truth = ros.collect(MarkerFrame, "/s2l/test/markers_truth", qos=qos_profile("/s2l/camera/markers"))
    tracker = ros.launch("s2l_drivers", "camera_tracker", source="topic")
    sim = ros.launch("s2l_drivers", "rig_sim", "--ros-args", "-r", "/s2l/camera/markers:=/s2l/test/markers_truth",
                     arm="camera", container="cross", payload_position="coor2", payload_mass_g=100.0,
                     noise=False, render="on", bypass_tracker=True, rate_factor=1.0,
                     maestro_port=str(tmp_path / "maestro"))

    def paired():
        stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in truth}
        return [m for m in tracked if (m.header.stamp.sec, m.header.stamp.nanosec) in stamps]

    assert ros.spin_until(lambda: len(paired()) >= 60, timeout=60), \
        (len(tracked), len(truth), ros.stop(tracker), ros.stop(sim))
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in truth}
    pairs = [(m, by_stamp[(m.header.stamp.sec, m.header.stamp.nanosec)]) for m in paired()]
    pairs = [(a, b) for a, b in pairs if any(a.visible)]   # after the tracker's reference frame
    assert len(pairs) >= 50
    t = np.array([np.asarray(a.xy, float).reshape(-1, 2) for a, _ in pairs])
    p = np.array([np.asarray(b.xy, float).reshape(-1, 2) for _, b in pairs])
    err = tracking_errors(t, p)
    assert np.mean(err <= 3.0) >= 0.98, np.percentile(err, [50, 90, 99])
    for proc in (tracker, sim):
        out = ros.stop(proc)
        assert proc.returncode == 0, out

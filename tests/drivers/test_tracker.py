"""Marker detection and identity on real OpenCV frames; the camera_tracker node on a video file
written with cv2.VideoWriter and on images over DDS."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from s2l_drivers.tracker import DetectorConfig, MarkerTracker, detect_markers

GREEN_BGR = (60, 255, 60)


def truth_positions(k: int, n: int = 19) -> np.ndarray:
    """A hanging-arm-like column of markers swinging sideways, frame k at 30 Hz."""
    y = 40 + 22 * np.arange(n)
    x = 320 + (0.12 * y) * np.sin(2 * np.pi * 1.2 * k / 30.0)
    return np.stack([x, y], axis=1)


def draw(points: np.ndarray, hide=()) -> np.ndarray:
    img = np.full((480, 640, 3), 30, np.uint8)
    cv2.rectangle(img, (300, 0), (340, 479), (90, 90, 200), -1)     # the arm body, not marker-coloured
    for j, (x, y) in enumerate(points):
        if j not in hide:
            cv2.circle(img, (int(round(x * 4)), int(round(y * 4))), 16, GREEN_BGR, -1, cv2.LINE_AA, shift=2)
    return img


def test_detects_all_markers_with_subpixel_centroids():
    pts = truth_positions(3)
    det = detect_markers(draw(pts), DetectorConfig())
    assert len(det) == 19
    err = np.linalg.norm(det[np.argsort(det[:, 1])] - pts, axis=1)
    assert err.max() < 0.5


def test_ids_stay_stable_and_occlusion_is_invisible_not_wrong():
    tracker = MarkerTracker(19, max_jump_px=25)
    for k in range(60):
        pts = truth_positions(k)
        hide = {7} if 20 <= k < 30 else set()
        xy, vis = tracker.update(detect_markers(draw(pts, hide), DetectorConfig()))
        expect_vis = np.array([j not in hide for j in range(19)])
        np.testing.assert_array_equal(vis, expect_vis)
        assert np.all(np.isnan(xy[~vis]))
        assert np.abs(xy[vis] - pts[vis]).max() < 0.6, f"frame {k}: an id jumped to another marker"
    assert tracker.ids[0] == "m00"


def test_no_reference_until_every_marker_is_seen():
    tracker = MarkerTracker(19)
    xy, vis = tracker.update(detect_markers(draw(truth_positions(0), hide={3}), DetectorConfig()))
    assert not vis.any() and not tracker.initialised


def test_bad_config_is_a_clear_error():
    with pytest.raises(ValueError, match="hsv_lo <= hsv_hi"):
        DetectorConfig(hsv_lo=(90, 0, 0), hsv_hi=(80, 255, 255)).validate()


def _write_video(path, frames, fps=30.0):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (640, 480))
    assert writer.isOpened()
    for f in frames:
        writer.write(f)
    writer.release()


@pytest.mark.ros
def test_camera_tracker_on_a_video_file(ros, tmp_path):
    from s2l_msgs.msg import MarkerFrame

    video = tmp_path / "ringdown.avi"
    _write_video(video, [draw(truth_positions(k)) for k in range(45)])
    got = ros.collect(MarkerFrame, "/s2l/camera/markers")
    ros.launch("s2l_drivers", "camera_tracker", source=str(video), realtime=False, wait_for_subscriber=True)
    assert ros.spin_until(lambda: len(got) >= 45, timeout=60), f"{len(got)} frames"
    assert [m.frame_index for m in got[:45]] == list(range(45))
    last = got[44]
    xy = np.asarray(last.xy, np.float32).reshape(-1, 2)
    assert all(last.visible) and last.marker_ids[18] == "m18"
    assert np.abs(xy - truth_positions(44)).max() < 1.5     # MJPG compression moves edges a little


@pytest.mark.ros
@pytest.mark.flaky(reruns=2)  # timing over DDS on 2 shared cores; a miss is a drop, not a bug
def test_camera_tracker_on_images_over_dds(ros):
    from sensor_msgs.msg import Image

    from s2l_msgs.msg import MarkerFrame

    got = ros.collect(MarkerFrame, "/s2l/camera/markers")
    pub = ros.publisher(Image, "/s2l/camera/image_raw")
    ros.launch("s2l_drivers", "camera_tracker")
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout=30)
    sent = 0
    # slow motion (a third of a frame step per image): best-effort images may drop, and this
    # test is about the transport, not about tracking across dropped frames
    while len(got) < 10 and sent < 300:
        frame = draw(truth_positions(sent / 3))
        msg = Image(height=480, width=640, encoding="bgr8", step=640 * 3, data=frame.tobytes())
        msg.header.stamp.sec = 100 + sent
        pub.publish(msg)
        sent += 1
        ros.spin_for(0.03)
    assert len(got) >= 10, "sensor-QoS images may drop, but most must arrive"
    m = got[-1]
    k = m.header.stamp.sec - 100
    assert all(m.visible)
    assert np.abs(np.asarray(m.xy).reshape(-1, 2) - truth_positions(k / 3)).max() < 0.6


def test_s2l_track_turns_a_video_into_a_marker_bag(tmp_path):
    import subprocess

    from rosbags.highlevel import AnyReader

    from ros_harness import executable_path

    video = tmp_path / "ringdown.avi"
    _write_video(video, [draw(truth_positions(k), hide={5} if k == 10 else ()) for k in range(30)])
    out = tmp_path / "markers"
    proc = subprocess.run([executable_path("s2l_drivers", "s2l-track"), str(video), "--out", str(out),
                           "--start-time", "1000"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    with AnyReader([out]) as reader:
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert len(msgs) == 30 and [m.frame_index for m in msgs] == list(range(30))
    assert msgs[3].header.stamp.sec == 1000 and msgs[3].header.stamp.nanosec == 100_000_000
    assert not msgs[10].visible[5] and np.isnan(msgs[10].xy[10]) and all(msgs[11].visible)
    xy = np.asarray(msgs[20].xy).reshape(-1, 2)
    assert np.abs(xy - truth_positions(20)).max() < 1.5
    bad = subprocess.run([executable_path("s2l_drivers", "s2l-track"), str(tmp_path / "none.avi"), "--out",
                          str(tmp_path / "x")], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "cannot open video file" in bad.stderr

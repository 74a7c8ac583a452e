"""camera_tracker on rendered sim frames: a video file written with cv2.VideoWriter, and rendered
images over DDS from rig_sim (compared with rig_sim's projected truth, published under another
name). Skipped, with the reason, when offscreen rendering is unavailable."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from s2l_drivers.sim.sensors import rendering_available

RENDER_OK, RENDER_WHY = rendering_available()
needs_render = pytest.mark.skipif(not RENDER_OK, reason=f"offscreen rendering unavailable: {RENDER_WHY}")


def tracking_errors(tracked: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Pixel errors of tracked (F, n, 2) vs projected truth (F, n, 2), NaN = invisible.

    The tracker names markers from its own first full frame, the sim from a rest frame; both go
    top to bottom, but two markers of a pair can swap. The id correspondence is fixed once from
    the first frame (nearest truth marker) and then kept: an id that jumps to another marker
    later shows up as a large error. Returns one error per marker visible in the truth; a marker
    the tracker missed counts as inf."""
    first = np.linalg.norm(tracked[0][:, None, :] - truth[0][None, :, :], axis=2)
    perm = np.nanargmin(np.where(np.isnan(first), np.inf, first), axis=1)   # tracker id -> truth id
    assert len(set(perm)) == len(perm), "tracker ids do not map one-to-one onto the markers"
    err = np.linalg.norm(tracked - truth[:, perm, :], axis=2)
    vis = ~np.isnan(truth[:, perm, 0])
    return np.where(np.isnan(err), np.inf, err)[vis]


def rendered_clip(seconds: float = 2.0):
    """Camera arm holding the cross: grasp, then the shake; rendered frames + projected truth."""
    from s2l_drivers.sim.params import SimParams
    from s2l_drivers.sim.stepper import RigSim

    sim = RigSim(SimParams.default("camera"), "cross", seed=0, noise=False)
    sim.set_object(100, "coor1")
    sim.set_targets(gripper=sim.gripper_closed)
    sim.step(500)
    sim.set_targets(shake=math.radians(14))
    frames = sim.step(70, render=True).frames
    sim.set_targets(shake=0.0)
    frames += sim.step(int(seconds * 1000) - 70, render=True).frames
    sim.close()
    return frames


@needs_render
@pytest.mark.ros
def test_camera_tracker_on_a_video_file_of_rendered_frames(ros, tmp_path):
    from s2l_msgs.msg import MarkerFrame

    frames = rendered_clip()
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

"""camera_tracker: camera frames -> tracked markers on camera/markers (MarkerFrame; /s2l/camera/markers).

Sources (parameter `source`): "topic" (sensor_msgs/Image on camera/image_raw, e.g. from
rig_sim's renderer), a camera device index ("0"), or a video file path. Detection and identity
rules are in s2l_drivers.tracker. Frames are published at the source's rate.

    ros2 run s2l_drivers camera_tracker --ros-args -p source:=0
"""
from __future__ import annotations

import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import Image

from s2l_common.diagnostics import RateMeter, diagnostic_array, diagnostic_status, status_name
from s2l_common.node_main import StartupError, run_node
from s2l_common.params import Param, ParameterError, ParamSchema
from s2l_common.topics import DIAGNOSTICS, qos_profile, topic
from s2l_msgs.msg import MarkerFrame

from .tracker import MAX_JUMP_PX, DetectorConfig, MarkerTracker, detect_markers, open_video


def _hsv_ok(v):
    return None if len(v) == 3 and all(0 <= int(x) <= 255 for x in v) else "need [H, S, V] with values 0..255"


# The detection defaults are the tracker core's, which rig_sim's in-process tracking
# (track_markers) uses as well: one tracker, one set of defaults.
PARAMS = ParamSchema(
    Param("source", "topic", "'topic' (sensor_msgs/Image on image_topic), a camera index ('0') or a "
          "video file path", read_only=True),
    Param("image_topic", "camera/image_raw", "image topic when source is 'topic' (relative names "
          "resolve in the node's namespace)", read_only=True),
    Param("n_markers", 19, "number of markers on the arm", min=1, max=200, read_only=True),
    Param("hsv_lo", list(DetectorConfig.hsv_lo), "lower HSV bound of the marker colour (OpenCV: H 0..179)",
          check=_hsv_ok),
    Param("hsv_hi", list(DetectorConfig.hsv_hi), "upper HSV bound of the marker colour", check=_hsv_ok),
    Param("min_area", DetectorConfig.min_area, "smallest marker blob [px]", min=1, max=100000),
    Param("max_area", DetectorConfig.max_area, "largest marker blob [px]", min=1, max=1000000),
    Param("max_jump_px", MAX_JUMP_PX, "largest frame-to-frame motion of a marker [px]", min=0.5, max=10000.0),
    Param("realtime", True, "video file source: publish at the file's frame rate (false: as fast as possible)",
          read_only=True),
    Param("wait_for_subscriber", False, "video file source: start reading only once camera/markers "
          "has a subscriber, so that no frame is lost to discovery", read_only=True),
    Param("frame_id", topic("camera/markers").frame_id, "header.frame_id of the published frames: "
          "the camera's optical frame", read_only=True),
)


def image_to_bgr(msg: Image) -> np.ndarray:
    """sensor_msgs/Image (bgr8, rgb8, bgra8, rgba8) -> HxWx3 BGR uint8, without cv_bridge."""
    channels = {"bgr8": 3, "rgb8": 3, "bgra8": 4, "rgba8": 4}.get(msg.encoding)
    if channels is None:
        raise ValueError(f"unsupported image encoding '{msg.encoding}' (use bgr8/rgb8/bgra8/rgba8)")
    buf = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)
    img = buf[:, :msg.width * channels].reshape(msg.height, msg.width, channels)
    if msg.encoding.startswith("rgb"):
        img = img[:, :, 2::-1]
    elif channels == 4:
        img = img[:, :, :3]
    return np.ascontiguousarray(img)


class CameraTracker(Node):
    def __init__(self, **node_kwargs):
        super().__init__("camera_tracker", **node_kwargs)
        self.p = PARAMS.declare(self)
        self.detector = DetectorConfig(tuple(self.p.hsv_lo), tuple(self.p.hsv_hi), self.p.min_area, self.p.max_area)
        try:
            self.detector.validate()
        except ValueError as exc:
            raise ParameterError(f"marker colour/size parameters: {exc}") from None
        self.tracker = MarkerTracker(self.p.n_markers, self.p.max_jump_px)
        self.pub = self.create_publisher(MarkerFrame, "camera/markers", qos_profile("camera/markers"))
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.name))
        wall = lambda: self.get_clock().now().nanoseconds * 1e-9  # noqa: E731
        self.rate = RateMeter(wall)
        self.frame_index = 0
        self.dropped = 0
        self.invisible = 0
        self.bad_frames = 0
        self.error = ""
        self._stop = threading.Event()
        self._thread = None
        if self.p.source == "topic":
            self.create_subscription(Image, self.p.image_topic, self.on_image, qos_profile("camera/image_raw"))
            self._last_stamp_ns = None
        else:
            try:
                self.cap = open_video(self.p.source)
            except OSError as exc:
                raise StartupError(str(exc)) from None
            self._thread = threading.Thread(target=self._read_video, daemon=True)
            self._thread.start()
        self.create_timer(1.0, self.on_diagnostics)
        self.get_logger().info(f"tracking {self.p.n_markers} markers from {self.p.source}")

    def process(self, bgr: np.ndarray, stamp) -> None:
        xy, visible = self.tracker.update(detect_markers(bgr, self.detector))
        msg = MarkerFrame(frame_index=self.frame_index, marker_ids=self.tracker.ids,
                          xy=xy.ravel().tolist(), visible=visible.tolist())
        msg.header.stamp = stamp
        msg.header.frame_id = self.p.frame_id
        self.pub.publish(msg)
        self.frame_index += 1
        self.invisible += int((~visible).sum())
        self.rate.tick()

    def on_image(self, msg: Image) -> None:
        try:
            bgr = image_to_bgr(msg)
        except ValueError as exc:
            self.bad_frames += 1
            self.error = str(exc)
            self.get_logger().error(self.error, throttle_duration_sec=5.0)
            return
        self.process(bgr, msg.header.stamp)

    def _read_video(self) -> None:
        import cv2

        fps = self.cap.get(cv2.CAP_PROP_FPS) or 30.0
        while self.p.wait_for_subscriber and self.pub.get_subscription_count() == 0:
            if self._stop.wait(0.05):
                return
        t_start = time.monotonic()
        while not self._stop.is_set():
            ok, frame = self.cap.read()
            if not ok:
                self.get_logger().info(f"end of video source after {self.frame_index} frames")
                break
            if self.p.realtime:
                delay = t_start + self.frame_index / fps - time.monotonic()
                if delay > 0:
                    self._stop.wait(delay)
            self.process(frame, self.get_clock().now().to_msg())

    def on_diagnostics(self) -> None:
        level = "warn" if self.error or self.bad_frames else "ok"
        msg = self.error or ("waiting for a reference frame with all markers" if not self.tracker.initialised
                             else "tracking")
        self.diag_pub.publish(diagnostic_array(self, diagnostic_status(
            status_name(self, "tracking"), str(self.p.source), level, msg,
            {"frame_rate_hz": f"{self.rate.rate():.1f}", "frames": self.frame_index,
             "bad_frames": self.bad_frames, "invisible_marker_frames": self.invisible})))

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self.cap.release()


def main(args=None):
    return run_node(CameraTracker, args)


if __name__ == "__main__":
    raise SystemExit(main())

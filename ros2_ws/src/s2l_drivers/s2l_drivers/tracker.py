"""Marker tracking on camera frames with OpenCV (ROS-free).

Detection: HSV colour threshold -> connected components -> centroids of blobs whose area is in
[min_area, max_area] px. Identity: the first frame in which exactly `n_markers` blobs are found
is the reference; its markers get ids "m00", "m01", ... ordered top to bottom of the image. Each
later frame is matched to the previous positions with `scipy.optimize.linear_sum_assignment`;
a marker with no detection within `max_jump_px` (times the frames it has been missing, so that
it is re-acquired after an occlusion) is reported `visible=False` with NaN coordinates — never a
guess — and keeps its last position for matching.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

#: Largest frame-to-frame motion of a marker [px] (camera_tracker's and rig_sim's default).
MAX_JUMP_PX = 25.0


@dataclass(frozen=True)
class DetectorConfig:
    hsv_lo: tuple = (40, 80, 80)       # OpenCV HSV: H 0..179, S and V 0..255
    hsv_hi: tuple = (85, 255, 255)
    min_area: int = 4                  # px
    max_area: int = 2000               # px

    def validate(self) -> None:
        if len(self.hsv_lo) != 3 or len(self.hsv_hi) != 3:
            raise ValueError("hsv_lo and hsv_hi need three values (H, S, V)")
        if not all(0 <= lo <= hi for lo, hi in zip(self.hsv_lo, self.hsv_hi)):
            raise ValueError(f"need 0 <= hsv_lo <= hsv_hi per component, got {self.hsv_lo} .. {self.hsv_hi}")
        if not 0 < self.min_area <= self.max_area:
            raise ValueError(f"need 0 < min_area <= max_area, got {self.min_area} .. {self.max_area}")


def detect_markers(frame_bgr: np.ndarray, config: DetectorConfig) -> np.ndarray:
    """(K, 2) float32 centroids (x, y) of the marker-coloured blobs in a BGR frame."""
    if frame_bgr.ndim != 3 or frame_bgr.shape[2] != 3:
        raise ValueError(f"expected an HxWx3 BGR frame, got shape {frame_bgr.shape}")
    hsv = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2HSV)
    mask = cv2.inRange(hsv, np.array(config.hsv_lo, np.uint8), np.array(config.hsv_hi, np.uint8))
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return np.zeros((0, 2), np.float32)
    area = stats[1:, cv2.CC_STAT_AREA]
    keep = (area >= config.min_area) & (area <= config.max_area)
    return centroids[1:][keep].astype(np.float32)


class MarkerTracker:
    def __init__(self, n_markers: int = 19, max_jump_px: float = MAX_JUMP_PX):
        if n_markers < 1:
            raise ValueError("n_markers must be >= 1")
        self.n = n_markers
        self.max_jump = max_jump_px
        self.ids = [f"m{i:02d}" for i in range(n_markers)]
        self.last: np.ndarray | None = None      # (n, 2) last known position per id
        self.missing = np.zeros(n_markers, int)  # frames since each id was last seen

    @property
    def initialised(self) -> bool:
        return self.last is not None

    def update(self, detections: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(xy (n, 2) float32 with NaN where not visible, visible (n,) bool) for one frame.

        Before the reference frame (exactly n detections) every marker is invisible."""
        xy = np.full((self.n, 2), np.nan, np.float32)
        visible = np.zeros(self.n, bool)
        if self.last is None:
            if len(detections) != self.n:
                return xy, visible
            order = np.argsort(detections[:, 1], kind="stable")   # top of the image first
            self.last = detections[order].astype(np.float64)
            return detections[order].astype(np.float32), np.ones(self.n, bool)
        if len(detections):
            cost = np.linalg.norm(self.last[:, None, :] - detections[None, :, :], axis=2)
            rows, cols = linear_sum_assignment(cost)
            # a marker unseen for m frames may have moved up to (m + 1) jumps: re-acquire it
            ok = cost[rows, cols] <= self.max_jump * (1 + self.missing[rows])
            rows, cols = rows[ok], cols[ok]
            xy[rows] = detections[cols]
            visible[rows] = True
            self.last[rows] = detections[cols]
        self.missing = np.where(visible, 0, self.missing + 1)
        return xy, visible

    def reset(self) -> None:
        self.last = None
        self.missing[:] = 0


def tracking_errors(tracked: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Pixel errors of tracked (F, n, 2) positions against the projected truth (F, n, 2); NaN
    marks an invisible marker. (The accuracy check of the tests and the benchmark.)

    The tracker names markers from its own first full frame, the simulator from a rest frame;
    both go top to bottom, but two markers of a pair can swap. The id correspondence is fixed
    once from the first frame (nearest truth marker) and then kept: an id that jumps to another
    marker later shows up as a large error. Returns one error per marker visible in the truth;
    a marker the tracker missed counts as inf."""
    first = np.linalg.norm(tracked[0][:, None, :] - truth[0][None, :, :], axis=2)
    perm = np.nanargmin(np.where(np.isnan(first), np.inf, first), axis=1)   # tracker id -> truth id
    if len(set(perm)) != len(perm):
        raise ValueError("tracker ids do not map one-to-one onto the markers")
    err = np.linalg.norm(tracked - truth[:, perm, :], axis=2)
    vis = ~np.isnan(truth[:, perm, 0])
    return np.where(np.isnan(err), np.inf, err)[vis]


def open_video(source):
    """cv2.VideoCapture for a device index (int or digit string) or a video file path."""
    if isinstance(source, int) or (isinstance(source, str) and source.isdigit()):
        cap = cv2.VideoCapture(int(source))
        what = f"camera device {source}"
    else:
        cap = cv2.VideoCapture(str(source))
        what = f"video file {source}"
    if not cap.isOpened():
        raise OSError(f"cannot open {what}: check that it exists and that OpenCV can read it")
    return cap

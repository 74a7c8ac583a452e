"""What the live view (``s2l_viz``) serves to Foxglove, ROS-free: the channels, and the messages
derived from the graph's topics.

Channels (Foxglove WebSocket, foxglove-sdk):

* every topic of the topic table and ``/diagnostics`` under its own name, forwarded as the CDR
  bytes received (schema encoding ``ros2msg`` with the definition rosbag2 stores, so Foxglove
  decodes them as it decodes a recorded bag): ``/s2l/task/state.state``, ``/s2l/com/estimate``,
  ``/s2l/camera/image_raw`` (throttled) ... read the same live and from a recording;
* ``/s2l/bending/ch/<channel>`` (``std_msgs/msg/Float64``, one message per sample, decimated to a
  rate, logged at the sample's acquisition time): one named series per gauge channel, the same
  topics ``s2l-bag export`` writes;
* ``/s2l/camera/marker_points`` (``visualization_msgs/msg/ImageMarker``, POINTS): the visible
  tracked markers of each MarkerFrame, drawn over the camera image by Foxglove's Image panel;
* ``/s2l/viz/decision`` (JSON, schema ``s2l.viz.Decision``): the readout output ȳ against the
  candidate target cells with each distance and the margin, one message per ComEstimate.
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from s2l_common.bags import make_msg, serialize
from s2l_common.bags.definitions import type_definition
from s2l_common.contract import stamp_to_ns
from s2l_common.labels import label_key
from s2l_common.plain import jsonable

from .bag_export import channel_topic, float64_cdr

DECISION_TOPIC = "/s2l/viz/decision"
#: The 4-module arm's gauge channels (s2l_drivers.sim SimParams.gauge_channel_names()).
DEFAULT_CHANNELS = tuple(f"gauge_m{m}_{g}" for m in range(1, 5) for g in "abc")
MARKER_POINTS_TOPIC = "/s2l/camera/marker_points"
IMAGE_MARKER = "visualization_msgs/msg/ImageMarker"
#: ImageMarker.POINTS / ADD (visualization_msgs/msg/ImageMarker.msg)
_POINTS, _ADD = 4, 0

DECISION_SCHEMA = {
    "title": "s2l.viz.Decision",
    "description": "the readout output ybar against the candidate targets (from a ComEstimate)",
    "type": "object",
    "properties": {
        "trial_id": {"type": "string"},
        "status": {"type": "string", "description": "'ok' or why there is no estimate"},
        "label": {"type": "string", "description": "decoded (nearest) target"},
        "y_bar": {"type": ["number", "null"], "description": "readout output, first component (bar: offset in cells)"},
        "output": {"type": "array", "items": {"type": ["number", "null"]}},
        "margin": {"type": ["number", "null"], "description": "second-nearest minus nearest distance"},
        "baseline": {"type": "number", "description": "0: the y of ybar and the targets in an x-y plot"},
        "targets": {"type": "array", "items": {"type": "object", "properties": {
            "label": {"type": "string"}, "cell": {"type": "number"},
            "distance": {"type": ["number", "null"]}, "decoded": {"type": "boolean"}}}},
        "model_id": {"type": "string"},
        "compute_ms": {"type": ["number", "null"]},
        "confidence": {"type": ["number", "null"],
                       "description": "1 - p-value of the runner-up (null: readout not calibrated)"},
        "prediction_level": {"type": ["number", "null"]},
        "prediction_set": {"type": "array", "items": {"type": "string"},
                           "description": "candidates within the conformal threshold at prediction_level"},
        "ood_score": {"type": ["number", "null"]},
        "ood_threshold": {"type": ["number", "null"]},
        "ood": {"type": "boolean", "description": "the window is out of the training distribution"},
        "window_s": {"type": ["number", "null"], "description": "the window the estimate decodes [s]"},
        "provisional": {"type": "boolean", "description": "anytime: a shorter window's estimate, the decision follows"},
    },
}


def ros_schema(msgtype: str) -> tuple[str, str, bytes]:
    """(schema name, schema encoding, definition) of a ROS type as Foxglove reads it from a bag.

    Raises:
        KeyError: the type is not in the typestore (ROS 2 Jazzy + s2l_msgs).
    """
    return msgtype, "ros2msg", type_definition(msgtype)[0].encode()


def target_cell(label: str, index: int) -> float:
    """The x position of a target in the decision plot: the bar's offset in cells ("+3" -> 3.0),
    otherwise the target's 1-based position in the candidate list (the cross's coor1..coor4)."""
    key = label_key(label)
    try:
        return float(int(key))
    except ValueError:
        return float(index + 1)


def decision(est: Any) -> dict:
    """The ``/s2l/viz/decision`` message of a ComEstimate (any object with its fields).

    Args:
        est: a ``s2l_msgs/msg/ComEstimate`` (rclpy or typestore message).

    Returns:
        A JSON-ready dict (NaN as null), see :data:`DECISION_SCHEMA`.
    """
    output = [float(v) for v in est.output]
    labels = list(est.target_labels)
    distances = [float(d) for d in est.target_distances]
    targets = [{"label": l, "cell": target_cell(l, k), "distance": distances[k] if k < len(distances) else math.nan,
                "decoded": l == est.label} for k, l in enumerate(labels)]
    return jsonable({"trial_id": est.trial_id, "status": est.status, "label": est.label,
                     "y_bar": output[0] if output else math.nan, "output": output,
                     "margin": float(est.margin), "baseline": 0.0, "targets": targets,
                     "model_id": est.model_id, "compute_ms": float(est.compute_ms),
                     "confidence": float(est.confidence), "prediction_level": float(est.prediction_level),
                     "prediction_set": list(est.prediction_set), "ood_score": float(est.ood_score),
                     "ood_threshold": float(est.ood_threshold),
                     # flagged whether the node rejected the window (status "ood: ...") or only warned
                     "ood": bool(est.ood_score > est.ood_threshold),
                     "window_s": float(est.window_s), "provisional": bool(est.provisional)})


def decision_json(est: Any) -> bytes:
    """:func:`decision` as strict JSON bytes."""
    return json.dumps(decision(est), allow_nan=False).encode()


class GaugeDecimator:
    """Picks the samples of SensorBlocks to serve per channel: every ``step``-th sample of the
    stream (by sample index, so the choice does not depend on block boundaries).

    Args:
        out_rate_hz: wanted samples per second per channel; at or above the stream's rate
            every sample is served.
    """

    def __init__(self, out_rate_hz: float):
        if not out_rate_hz > 0:
            raise ValueError(f"out_rate_hz must be > 0, got {out_rate_hz}")
        self.out_rate_hz = float(out_rate_hz)

    def step(self, rate_hz: float) -> int:
        return max(1, int(round(rate_hz / self.out_rate_hz)))

    def select(self, first_index: int, n: int, rate_hz: float) -> np.ndarray:
        """Row indices (0..n-1) of a block whose first sample has index ``first_index``."""
        step = self.step(rate_hz)
        k0 = (-first_index) % step
        return np.arange(k0, n, step)


def block_samples(stamp_ns: int, first_index: int, channels: Sequence[str], rate_hz: float, data: Any,
                  decimator: GaugeDecimator, sensing: str = "bending") -> list[tuple[str, int, bytes]]:
    """The per-channel messages of one SensorBlock: ``(topic, log time, Float64 CDR)``.

    Args:
        stamp_ns: the block's stamp (its first sample) [ns].
        first_index: its first_sample_index.
        channels: its channel names.
        rate_hz: its sample rate.
        data: its sample-major data (len = samples x channels).
        decimator: which samples to serve.
        sensing: the stream ("bending").

    Returns:
        Sample-major, channel-minor messages, in time order.

    Raises:
        ValueError: the data does not fill whole samples of the channels.
    """
    a = np.asarray(data, np.float32)
    c = len(channels)
    if c == 0 or a.size % c:
        raise ValueError(f"SensorBlock data of {a.size} values is not whole samples of {c} channels")
    a = a.reshape(-1, c)
    rows = decimator.select(int(first_index), a.shape[0], float(rate_hz))
    if rows.size == 0:
        return []
    times = stamp_ns + np.round(rows * (1e9 / rate_hz)).astype(np.int64)
    topics = [channel_topic(sensing, name) for name in channels]
    per_channel = [float64_cdr(a[rows, j]) for j in range(c)]
    return [(topics[j], int(t), per_channel[j][i]) for i, t in enumerate(times.tolist()) for j in range(c)]


def marker_points(stamp, frame_id: str, xy: Sequence[float], visible: Sequence[bool],
                  radius_px: float = 4.0) -> bytes:
    """The ``visualization_msgs/msg/ImageMarker`` (POINTS, CDR) of a MarkerFrame's visible markers.

    Args:
        stamp: the frame's ``header.stamp`` (``sec``, ``nanosec``).
        frame_id: the frame's ``header.frame_id`` (the camera's optical frame).
        xy: interleaved pixel coordinates (x0, y0, x1, y1, ...).
        visible: per marker, whether it was found.
        radius_px: the point size [px].

    Returns:
        CDR bytes of the marker (id 0, namespace "s2l_markers", green points).
    """
    from s2l_common.bags.typestore import time_msg

    pts = np.asarray(xy, np.float64).reshape(-1, 2)
    vis = np.asarray(visible, bool)
    Point = lambda x, y: make_msg("geometry_msgs/msg/Point", x=float(x), y=float(y), z=0.0)  # noqa: E731
    color = make_msg("std_msgs/msg/ColorRGBA", r=0.1, g=1.0, b=0.2, a=1.0)
    points = [Point(x, y) for (x, y), v in zip(pts, vis) if v and math.isfinite(x) and math.isfinite(y)]
    ns = stamp_to_ns(stamp)
    msg = make_msg(IMAGE_MARKER, header=make_msg("std_msgs/msg/Header", stamp=time_msg(ns), frame_id=frame_id),
                   ns="s2l_markers", id=0, type=_POINTS, action=_ADD, position=Point(0, 0), scale=float(radius_px),
                   outline_color=color, filled=1, fill_color=color,
                   lifetime=make_msg("builtin_interfaces/msg/Duration", sec=0, nanosec=0),
                   points=points, outline_colors=[])
    return serialize(msg, IMAGE_MARKER)


def channel_names(spec: str) -> list[str]:
    """Gauge channel names from the daq_driver's spelling: a range ``ai0:11`` or a comma list.

    Raises:
        ValueError: no names, or a name that cannot be a topic name token.
    """
    from s2l_drivers.daq import DaqConfig

    names = DaqConfig(channels=spec).channel_names() if spec.strip() else []
    if not names:
        raise ValueError(f"no channel names in {spec!r}; give a range like ai0:11 or a comma list")
    for n in names:
        channel_topic("bending", n)
    return names


class Throttle:
    """At most ``rate_hz`` events per second of a clock (``rate_hz`` 0: none pass)."""

    def __init__(self, rate_hz: float):
        self.period = math.inf if rate_hz <= 0 else 1.0 / rate_hz
        self._next: float | None = None

    def allow(self, now: float) -> bool:
        if self.period == math.inf:
            return False
        if self._next is None or now >= self._next:
            self._next = now + self.period
            return True
        return False


__all__ = ["DECISION_TOPIC", "DEFAULT_CHANNELS", "channel_names", "MARKER_POINTS_TOPIC", "IMAGE_MARKER",
           "DECISION_SCHEMA", "ros_schema", "target_cell", "decision", "decision_json", "GaugeDecimator",
           "block_samples", "marker_points", "Throttle"]

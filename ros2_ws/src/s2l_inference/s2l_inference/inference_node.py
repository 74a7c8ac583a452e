"""inference_node: ringdown windows of the sensor streams -> ComEstimate on com/estimate.

Subscribes bending/raw (SensorBlock), camera/markers (MarkerFrame) and trial/events
(TrialEvent); serves inference/load_readout (names relative to the node's namespace: /s2l/...
by default). At SHAKE_END it opens the trial's window and publishes one
ComEstimate per trial when the window's last sample has arrived (by sample index and stamps,
never by wall-clock waits, so replayed bags and use_sim_time work), or with `status` saying why
there is no estimate. The window logic and checks are in s2l_inference.engine (windows cut by
s2l_inference.windows, as offline training cuts them); this node only converts messages.
Behaviour, parameters and status strings: docs/inference_node.md.

    ros2 run s2l_inference inference_node --ros-args -p readout:=bar60.npz -p candidates:="-3,+3"
    ros2 service call /s2l/inference/load_readout s2l_msgs/srv/LoadReadout "{path: other.npz}"
"""
from __future__ import annotations

import collections
import dataclasses
import math
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from s2l_common.contract import set_stamp
from s2l_common.diagnostics import diagnostic_array, diagnostic_status, status_name
from s2l_common.node_main import run_node
from s2l_common.params import Param, ParameterError, ParamSchema
from s2l_common.paths import free_path
from s2l_common.topics import DIAGNOSTICS, qos_profile
from s2l_msgs.msg import ComEstimate, MarkerFrame, SensorBlock, TrialEvent
from s2l_msgs.srv import LoadReadout

from .active_readout import model_id_of
from .core import Readout, S2LError
from .engine import InferenceEngine, WindowResult
from .offline.update_names import update_base
from .windows import SATURATION_V

LOAD_SERVICE = "inference/load_readout"


def _labels(text: str) -> list[str]:
    return [c.strip() for c in text.split(",") if c.strip()]


PARAMS = ParamSchema(
    Param("readout", "", "model file (.npz from Readout.save) loaded at start-up; empty = none "
          f"(load one later through {LOAD_SERVICE})", read_only=True),
    Param("window_s", -1.0, "observation window [s]; < 0 = the model file's training window",
          min=-1.0, max=60.0, read_only=True),
    Param("delay_s", -1.0, "window start after SHAKE_END [s]; < 0 = the model file's delay",
          min=-1.0, max=60.0, read_only=True),
    Param("candidates", "", "comma-separated target labels to decode among, e.g. \"-3,+3\"; "
          "empty = all of the model's targets", read_only=True),
    Param("buffer_s", 10.0, "length of each sensor ring buffer [s]; must exceed delay + window",
          min=1.0, max=600.0, read_only=True),
    Param("saturation_v", SATURATION_V, "a gauge sample whose magnitude is at or above this [V] marks "
          "the window saturated", min=0.0, max=1000.0, read_only=True),
    Param("camera_rate_hz", 30.0, "nominal frame rate of camera/markers [Hz] (MarkerFrame "
          "carries no rate); a camera readout must have been trained at it",
          min=1.0, max=1000.0, read_only=True),
    Param("ood_action", "reject", "a window the calibrated readout flags out of distribution: "
          "'reject' = status \"ood: ...\" and no label (the robot does not act on it), 'warn' = the "
          "estimate as usual, the flag in ood_score and a warning (e.g. an extrapolation experiment)",
          choices=("reject", "warn"), read_only=True),
    Param("anytime_readouts", "", "comma-separated model files of the start-up readout for shorter "
          "windows (s2l-train --anytime-windows): each trial gets a provisional estimate per window "
          "and ends at the first decision of the anytime rule; empty = one estimate at the full "
          "window. A readout loaded later through the service has no ladder", read_only=True),
    Param("anytime_confidence", 0.9, "anytime: the confidence each agreeing window must reach",
          min=0.0, max=1.0, read_only=True),
    Param("anytime_agree", 3, "anytime: how many consecutive windows must give the same label",
          min=1, max=20, read_only=True),
    Param("online_update", False, "labelled trials (TrialEvent.label: CollectTrials) are added to the active "
          "readout once their estimate is out (Readout.update: the exact refit from the model's moments); "
          "windows already open keep the readout they opened with, as after load_readout", read_only=True),
    Param("online_forgetting", 1.0, "online update: the earlier trials' weight per update (1 = keep "
          "everything: the exact refit on every trial)", min=1e-3, max=1.0, read_only=True),
    Param("online_update_dir", "", "online update: folder each updated readout is saved to as "
          "<model>.update<N>.npz (its id is then the file's); empty = in memory only (id <model id>+u<N>)",
          read_only=True),
)


class InferenceNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("inference_node", **node_kwargs)
        self.p = PARAMS.declare(self)
        log = self.get_logger()
        # One throttled call site for stream warnings; counts go to /diagnostics.
        # last-sample-arrival -> published latencies of the recent estimates [ms]
        self.latencies_ms: collections.deque = collections.deque(maxlen=1000)
        self.engine = InferenceEngine(
            buffer_s=self.p.buffer_s, saturation_v=self.p.saturation_v, window_s=self.p.window_s,
            delay_s=self.p.delay_s, candidates=_labels(self.p.candidates),
            camera_rate_hz=self.p.camera_rate_hz, reject_ood=self.p.ood_action == "reject",
            anytime_confidence=self.p.anytime_confidence, anytime_agree=self.p.anytime_agree,
            online_update=self.p.online_update, online_forgetting=self.p.online_forgetting,
            warn=lambda msg: log.warning(msg, throttle_duration_sec=5.0))
        if self.p.online_update and self.p.anytime_readouts:
            raise ParameterError("online_update and anytime_readouts cannot be combined: the ladder's shorter "
                                 "readouts would no longer match the updated one (leave one of them empty)")
        if self.p.online_update_dir and not self.p.online_update:
            raise ParameterError("online_update_dir is set but online_update is false: set online_update:=true "
                                 "(or leave online_update_dir empty)")
        if self.p.online_update_dir and not Path(self.p.online_update_dir).is_dir():
            raise ParameterError(f"parameter 'online_update_dir': {self.p.online_update_dir} is not a folder; "
                                 "create it first (or leave it empty to keep updates in memory)")
        self.updates_saved = 0
        if self.p.readout:
            self._load(self.p.readout, at_startup=True)
        else:
            log.info(f"no readout given: every trial reports '{self.engine.no_readout_status}'")
        self.estimate_pub = self.create_publisher(ComEstimate, "com/estimate", qos_profile("com/estimate"))
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.name))
        self.create_subscription(SensorBlock, "bending/raw", self.on_block, qos_profile("bending/raw"))
        self.create_subscription(MarkerFrame, "camera/markers", self.on_frame, qos_profile("camera/markers"))
        self.create_subscription(TrialEvent, "trial/events", self.on_event, qos_profile("trial/events"))
        self.create_service(LoadReadout, LOAD_SERVICE, self.on_load_readout)
        self.create_timer(1.0, self.on_diagnostics)

    # -- readout ---------------------------------------------------------------------------

    def _load(self, path: str, at_startup: bool = False) -> tuple[bool, str, str]:
        try:
            # the ladder belongs to the start-up readout (trained with it): a later load has none
            active = self.engine.load(path, anytime=_labels(self.p.anytime_readouts) if at_startup else ())
        except S2LError as exc:
            reason = str(exc)
            if at_startup:
                # Start anyway: the graph keeps running and every trial says why.
                self.engine.set_load_failure(reason)
                self.get_logger().error(f"readout not loaded: {reason}")
            else:
                self.get_logger().error(f"load_readout refused, keeping "
                                        f"{self.engine.active.model_id if self.engine.active else 'no readout'}: "
                                        f"{reason}")
            return False, reason, ""
        self.get_logger().info(active.describe())
        if self.p.online_update and active.readout.moments is None:
            self.get_logger().warning(f"online_update: {path} has no training statistics (model file format < 4): "
                                      "labelled trials cannot update it; refit it once with s2l-train")
        return True, active.describe(), active.model_id

    def on_load_readout(self, request, response):
        # Windows already open keep the readout active when they opened (engine rule).
        response.ok, response.message, response.model_id = self._load(request.path)
        return response

    # -- streams ---------------------------------------------------------------------------

    def on_block(self, msg: SensorBlock) -> None:
        self._publish(self.engine.add_block(msg), time.perf_counter())

    def on_frame(self, msg: MarkerFrame) -> None:
        self._publish(self.engine.add_frame(msg), time.perf_counter())

    def on_event(self, msg: TrialEvent) -> None:
        self._publish(self.engine.event(msg), time.perf_counter())

    def _save_updates(self) -> None:
        """Report (and, with online_update_dir, save) the readouts the engine updated online."""
        while self.engine.updates:
            trial_id, active = self.engine.updates.pop(0)
            ro = active.readout
            where = "in memory"
            if self.p.online_update_dir:
                stem = update_base(Path(active.path))
                path = free_path(Path(self.p.online_update_dir) / f"{stem}.update{len(ro.lineage)}.npz")
                try:
                    ro.save(path)
                    back = Readout.load(path)   # the file's checksum names the model
                    saved = dataclasses.replace(active, readout=back, path=str(path),
                                                model_id=model_id_of(back, str(path)))
                except (S2LError, OSError) as exc:
                    self.get_logger().error(f"updated readout not saved to {path} ({exc}); it stays active in memory")
                else:
                    self.engine.replace_active(active, saved)
                    active, where = saved, f"saved to {path}"
                    self.updates_saved += 1
            self.get_logger().info(f"readout updated with trial {trial_id}: {len(ro.train_trial_ids)} training "
                                   f"trials, {active.model_id}, {where}")

    def _publish(self, results: list[WindowResult], arrived: float) -> None:
        """`arrived`: when the callback of the message that completed the windows began."""
        for r in results:
            msg = ComEstimate(trial_id=r.trial_id, model_id=r.model_id, sensing=r.sensing,
                              representation=r.representation, label=r.label, status=r.status)
            set_stamp(msg.header.stamp, r.stamp_ns)
            msg.output = [float(v) for v in r.output]
            msg.offset = float(r.offset)
            msg.target_labels = list(r.target_labels)
            msg.target_distances = [float(v) for v in r.target_distances]
            msg.margin = float(r.margin) if math.isfinite(r.margin) else math.nan
            msg.compute_ms = float(r.compute_ms)
            msg.confidence = float(r.confidence)
            msg.prediction_level = float(r.prediction_level)
            msg.prediction_set = list(r.prediction_set)
            msg.target_p_values = [float(v) for v in r.target_p_values]
            msg.ood_score = float(r.ood_score)
            msg.ood_threshold = float(r.ood_threshold)
            msg.window_s = float(r.window_s)
            msg.provisional = bool(r.provisional)
            self.estimate_pub.publish(msg)
            # arrival of the window's last sample -> ComEstimate published (reported in /diagnostics)
            self.latencies_ms.append((time.perf_counter() - arrived) * 1e3)
            if r.ok:
                conf = f", confidence {r.confidence:.2f}" if math.isfinite(r.confidence) else ""
                self.get_logger().info(f"trial {r.trial_id}: {r.label} (margin {r.margin:.3f}{conf}, "
                                       f"{r.compute_ms:.2f} ms)")
                if r.ood_score > r.ood_threshold:   # ood_action warn
                    self.get_logger().warning(f"trial {r.trial_id}: the window is out of the training "
                                              f"distribution (score {r.ood_score:.3g} > {r.ood_threshold:.3g})")
            else:
                self.get_logger().warning(f"trial {r.trial_id}: no estimate: {r.status}")
        self._save_updates()

    def on_diagnostics(self) -> None:
        e = self.engine
        c = e.counters
        bend = e.rings["bending"]
        cam = e.rings["camera"]
        dropped = c.blocks_dropped + c.frames_dropped
        level = "warn" if e.active is None or dropped or bend.gaps or cam.gaps else "ok"   # jumps are gaps
        message = (e.active.model_id if e.active else e.no_readout_status)
        self.diag_pub.publish(diagnostic_array(self, diagnostic_status(
            status_name(self, "readout"), self.get_fully_qualified_name(), level, message,
            {"blocks_received": c.blocks_received, "blocks_dropped": c.blocks_dropped,
             "frames_received": c.frames_received, "frames_dropped": c.frames_dropped,
             "gaps": bend.gaps + cam.gaps, "samples_lost": bend.samples_lost + cam.samples_lost,
             "index_jumps": bend.index_jumps + cam.index_jumps,
             "trials_estimated": c.trials_estimated, "trials_without_estimate": c.trials_failed,
             "trials_before_start": c.trials_before_start,
             "last_compute_ms": f"{c.last_compute_ms:.3f}", "open_windows": len(e.open),
             "model_id": e.active.model_id if e.active else "",
             "online_updates": len(e.active.readout.lineage) if e.active else 0,
             **_latency_stats(self.latencies_ms)})))


def _latency_stats(values) -> dict:
    if not values:
        return {"latency_n": 0}
    v = sorted(values)
    pick = lambda q: v[min(len(v) - 1, int(round(q * (len(v) - 1))))]  # noqa: E731
    return {"latency_n": len(v), "latency_p50_ms": f"{pick(0.5):.3f}", "latency_p99_ms": f"{pick(0.99):.3f}",
            "latency_max_ms": f"{v[-1]:.3f}"}


def main(args=None):
    return run_node(InferenceNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

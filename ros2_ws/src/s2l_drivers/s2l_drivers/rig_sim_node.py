"""rig_sim: the simulated rig (MuJoCo, s2l_drivers.sim) as a node, in place of the real rig's
drivers daq_driver + camera + Maestro board.

One loop thread advances `RigSim` (1 step = 1 ms = one gauge sample), paced to wall time x
`rate_factor` (0 = as fast as possible), and publishes, all stamped on the sim clock (epoch =
wall time at start, so stamps look like real times); names relative to the node's namespace
(/s2l by default), frames from the topic table:

    /clock                  rosgraph_msgs/Clock     every clock_period_ms of sim time (the graph
                                                    runs with use_sim_time:=true; a second rig in
                                                    the same domain remaps it, e.g.
                                                    -r /clock:=/rig2/clock, for all its nodes)
    bending/raw             s2l_msgs/SensorBlock    block_samples per block, continuous
                                                    first_sample_index, stamp = first sample
    camera/image_raw        sensor_msgs/Image       bgr8 at the camera's 30 Hz, when rendering
                                                    (best effort: a busy subscriber loses some)
    camera/markers          s2l_msgs/MarkerFrame    every rendered frame tracked in this process,
                                                    with track_markers; or the projected truth,
                                                    with bypass_tracker; else not published
    sim/truth               s2l_msgs/SimTruth       truth_rate_hz
    /diagnostics            real-time factor, rates, rendering, tracking, emulator errors,
                            another clock or markers publisher (1 Hz wall)

Rendered frames go to a frame worker thread (ordered_worker.py) that tracks and publishes them
in order while the loop steps and renders on; it never drops one (the loop waits for it).

The simulated servo controller is a pseudo-terminal speaking the Maestro protocol at
`maestro_port`: the real servo_driver drives the simulated arm through pyserial exactly as it
drives the board. Each step chunk takes the board's (ramped) pulse widths, maps them to angles
with the servo map and feeds them to the simulated hobby servos.

Fault injection (s2l_drivers.rig_faults; docs/drivers.md "Fault injection"), std_srvs/Trigger
services whose answer names the fault's sample range and sim-time stamps; the lengths are
parameters that may be set while running:

    rig_sim/fault/unplug_maestro    the Maestro's pty closed for fault_unplug_s [s of sim time],
                                    then a new one behind the same path (servo_driver reconnects)
    rig_sim/fault/drop_samples      the next fault_gap_samples samples not published, from the
                                    next block on: a first_sample_index gap (a DAQ overrun)
    rig_sim/fault/nan_burst         fault_nan_samples samples NaN on fault_nan_channels (empty:
                                    all), from the next sample on (an open bridge)

    ros2 run s2l_drivers rig_sim --ros-args -p container:=bar -p payload_position:=+4
    ros2 run s2l_drivers servo_driver --ros-args -p port:=/tmp/s2l_rig_sim/maestro -p use_sim_time:=true
"""
from __future__ import annotations

import array
import math
import os
import threading
import time

import cv2
import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Image
from std_srvs.srv import Trigger

from s2l_common.blocks import pack
from s2l_common.contract import set_stamp
from s2l_common.diagnostics import diagnostic_array, diagnostic_status, status_name
from s2l_common.labels import CROSS_LABELS
from s2l_common.node_main import StartupError, run_node
from s2l_common.params import Param, ParameterError, ParamSchema
from s2l_common.topics import CLOCK, DIAGNOSTICS, qos_profile, topic
from s2l_msgs.msg import MarkerFrame, SensorBlock, SimTruth

from . import rig_faults
from .maestro import MaestroEmulator, decode_errors
from .maestro_script import IMPULSE_SUBROUTINE, ScriptError, Subroutine, load_script, shake_pulse
from .ordered_worker import OrderedWorker
from .servo_map import SERVO_NAMES, ServoMapError, load_servo_map
from .sim.cli import load_params
from .sim.params import ARM_VARIANTS, CONTAINERS, SimParamError, TrialSpec, format_bar_label
from .sim.sensors import RenderUnavailable, rendering_available
from .sim.stepper import RigSim
from .tracker import DetectorConfig, MarkerTracker, detect_markers

#: Rendered frames that may wait for the frame worker (tracking, publishing) before the loop waits:
#: about 130 ms of frames absorb a slow frame (preemption on a busy machine) without holding the sim.
FRAME_QUEUE = 4

PARAMS = ParamSchema(
    Param("arm", "bending", "arm variant: bending (4 modules, 12 gauges) or camera (3 modules, "
          "19 markers)", choices=ARM_VARIANTS, read_only=True),
    Param("container", "bar", "container held by the gripper", choices=CONTAINERS, read_only=True),
    Param("payload_mass_g", 60.0, "hidden payload mass [g]", min=0.0, max=1000.0, read_only=True),
    Param("payload_position", "+4", "payload position: cross coor1..coor4; bar cell offset from the "
          "bar's centre -4..+4 (the first grasp is at the centre, so this is the first label)",
          read_only=True),
    Param("seed", 0, "seed of the per-grasp variability and sensor noise", min=0, max=2**31 - 1,
          read_only=True),
    Param("noise", True, "sensor noise and per-grasp variability (false: the ideal rig)", read_only=True),
    Param("sim_params", "", "simulation parameter file (YAML from `s2l-sim params`); empty: defaults",
          read_only=True),
    Param("render", "auto", "camera images on camera/image_raw: auto (when EGL/OSMesa works), "
          "on (refuse to start without), off", choices=("auto", "on", "off"), read_only=True),
    Param("bypass_tracker", False, "publish camera/markers from the projected truth (no "
          "camera_tracker needed)", read_only=True),
    Param("track_markers", False, "track every rendered frame in this process with camera_tracker's "
          "code (s2l_drivers.tracker, its default parameters) and publish camera/markers: no frame is "
          "lost, unlike images over DDS (needs rendering; not with bypass_tracker)", read_only=True),
    Param("rate_factor", 1.0, "sim time per wall time: 1 real time, 2 twice as fast, 0 as fast as "
          "possible", min=0.0, max=100.0, read_only=True),
    Param("max_catch_up_ms", 10.0, "how far behind its wall-clock schedule the simulation may fall "
          "and still catch up by stepping faster than rate_factor [ms of wall time]; further behind it "
          "resumes pacing from now (lag_resets, clock_behind_wall_ms). Short, because while it catches "
          "up a servo command's wall-time latency (servo_driver's loop, DDS, the serial line) lasts "
          "longer in sim time: the shake impulse the rig receives would change its shape",
          min=0.0, max=1000.0, read_only=True),
    Param("block_samples", 20, "gauge samples per SensorBlock", min=1, max=1000, read_only=True),
    Param("clock_period_ms", 5, "sim time between /clock messages (and servo command pick-ups) [ms]",
          min=1, max=100, read_only=True),
    Param("truth_rate_hz", 10.0, "rate of sim/truth [Hz of sim time]", min=0.1, max=100.0,
          read_only=True),
    Param("maestro_port", "/tmp/s2l_rig_sim/maestro", "path of the simulated Maestro's pseudo-terminal "
          "(a symlink; give it to servo_driver as port); a file or folder already there is refused, "
          "never replaced", read_only=True),
    Param("servo_map", "", "servo map YAML (empty: the package's config/servo_map.yaml)", read_only=True),
    Param("board_script", "", "the script stored on the simulated Maestro (empty: the package's "
          "config/maestro_script.txt, as servo_driver's board_script)", read_only=True),
    # fault injection (rig_sim/fault/... services; docs/drivers.md): settable while running
    Param("fault_unplug_s", 2.0, "rig_sim/fault/unplug_maestro: how long the Maestro stays unplugged "
          "[s of sim time]", min=0.001, max=600.0),
    Param("fault_gap_samples", 100, "rig_sim/fault/drop_samples: gauge samples left out (a gap in "
          "first_sample_index, from the next block on)", min=1, max=600_000),
    Param("fault_nan_samples", 100, "rig_sim/fault/nan_burst: gauge samples that read NaN (from the "
          "next sample on)", min=1, max=600_000),
    Param("fault_nan_channels", "", "rig_sim/fault/nan_burst: comma-separated gauge channels that read "
          "NaN (an open bridge); empty = every channel"),
)

#: The fault-injection services (std_srvs/Trigger; relative names) and the fault each one injects.
FAULT_SERVICES = {"rig_sim/fault/unplug_maestro": "unplug_maestro",
                  "rig_sim/fault/drop_samples": "drop_samples",
                  "rig_sim/fault/nan_burst": "nan_burst"}
#: The parameter that gives each fault's length.
FAULT_LENGTH = {"unplug_maestro": "fault_unplug_s", "drop_samples": "fault_gap_samples",
                "nan_burst": "fault_nan_samples"}


def stamp(ns: int) -> Time:
    """A builtin_interfaces Time of ``ns`` nanoseconds (the contract's conversion)."""
    t = Time()
    set_stamp(t, ns)
    return t


class RigSimNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("rig_sim", **node_kwargs)
        self._yaml_typed_overrides_as_text()
        self.p = PARAMS.declare(self)
        log = self.get_logger()
        try:
            sim_params = load_params(self.p.arm, self.p.sim_params or None)
        except (OSError, SimParamError, ValueError) as exc:
            raise ParameterError(f"parameter 'sim_params' = {self.p.sim_params!r}: {exc}") from None
        try:
            TrialSpec.make(self.p.container, self.p.payload_mass_g, self.p.payload_position, params=sim_params)
        except SimParamError as exc:
            allowed = ", ".join(CROSS_LABELS) if self.p.container == "cross" else "-4..+4"
            raise ParameterError(f"parameter 'payload_position' = {self.p.payload_position!r}: {exc} "
                                 f"(container {self.p.container}: allowed {allowed})") from None
        try:
            self.servos = load_servo_map(self.p.servo_map or None)
        except ServoMapError as exc:
            raise ParameterError(f"parameter 'servo_map': {exc}") from None
        try:
            self.script = load_script(self.p.board_script or None)
        except ScriptError as exc:
            raise ParameterError(f"parameter 'board_script': {exc}") from None
        self.impulse = self._impulse_pulse()
        self._script_started: tuple[Subroutine, float] | None = None   # (subroutine, start_s)
        self.board_impulses = 0
        if self.p.track_markers and self.p.bypass_tracker:
            raise ParameterError("parameters 'track_markers' and 'bypass_tracker' are both true: camera/markers "
                                 "needs one source; allowed: track_markers:=true (rendered frames, tracked) or "
                                 "bypass_tracker:=true (the projected truth), not both")
        if self.p.track_markers and self.p.render == "off":
            raise ParameterError("parameter 'track_markers' = true needs rendered frames, but render:=off; allowed: "
                                 "render:=auto or render:=on (or bypass_tracker:=true for the projected truth "
                                 "without rendering)")
        self.render_reason = "off"
        self.rendering = False
        if self.p.render != "off":
            ok, why = rendering_available()
            if ok:
                self.rendering, self.render_reason = True, why
            elif self.p.render == "on":
                raise StartupError(f"render:=on but offscreen rendering is unavailable ({why}); use "
                                   "render:=auto/off, or install libegl1 libegl-mesa0 libgl1-mesa-dri")
            else:
                self.render_reason = f"unavailable: {why}"
                log.warning(f"rendering unavailable ({why}): no camera/image_raw"
                            f"{' and no camera/markers (track_markers)' if self.p.track_markers else ''}; "
                            "everything else runs")

        # sim clock epoch = wall time now (whole ms), so that stamps look like real times; the loop
        # sets it again when the sim clock starts (_loop)
        sim_params.epoch_ns = (time.time_ns() // 1_000_000) * 1_000_000
        self.sim = RigSim(sim_params, self.p.container, seed=self.p.seed, noise=self.p.noise)
        self.sim.set_object(self.p.payload_mass_g, self.p.payload_position)
        self.dt = self.sim.dt
        self.channel_names = list(sim_params.gauge_channel_names())
        self.marker_ids = sim_params.marker_ids()
        self.range_v = sim_params.gauges.range_v - self.sim.gauge_model.lsb

        port_dir = os.path.dirname(os.path.abspath(self.p.maestro_port))
        try:
            os.makedirs(port_dir, exist_ok=True)
            channels = max(6, 1 + max(s.channel for s in self.servos.values()))
            self.board = MaestroEmulator(self.p.maestro_port, channels=channels, on_target=self._on_target,
                                         script=self.script, on_script=self._on_script,
                                         script_clock=lambda: self.sim.time_s)
        except FileExistsError as exc:   # the path (or its folder) is something of the user's
            raise ParameterError(f"parameter 'maestro_port' = {self.p.maestro_port!r}: {exc}") from None
        except OSError as exc:
            raise StartupError(f"cannot create the simulated Maestro at maestro_port "
                               f"{self.p.maestro_port}: {exc}") from None
        self.targets_received = 0
        self._setup_faults()

        self.frames = {name: topic(name).frame_id for name in ("bending/raw", "camera/image_raw",
                                                               "camera/markers", "sim/truth")}
        self.block_pub = self.create_publisher(SensorBlock, "bending/raw", qos_profile("bending/raw"))
        self.truth_pub = self.create_publisher(SimTruth, "sim/truth", qos_profile("sim/truth"))
        self.clock_pub = self.create_publisher(ClockMsg, CLOCK.name, qos_profile(CLOCK.name))
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.name))
        self.image_pub = (self.create_publisher(Image, "camera/image_raw", qos_profile("camera/image_raw"))
                          if self.rendering else None)
        self.marker_pub = (self.create_publisher(MarkerFrame, "camera/markers", qos_profile("camera/markers"))
                           if self.p.bypass_tracker or self.p.track_markers else None)
        # In-process tracking: a frame is tracked where it is rendered, so every frame is. (Images
        # crossing DDS to camera_tracker are best effort: 640x480 at 30 Hz between two Python
        # processes delivered 16.5 frames/s on this machine.) The same code and defaults as
        # camera_tracker.
        self.detector = DetectorConfig()
        self.tracker = MarkerTracker(len(self.marker_ids))
        self._track_s: list[float] = []   # tracking time per frame since the last diagnostics
        # Rendered frames are tracked and published by a worker thread while the loop steps and
        # renders the next one; the loop waits when FRAME_QUEUE frames wait (none is dropped).
        self.frame_worker = (OrderedWorker(self._publish_frame, depth=FRAME_QUEUE, name="rig_sim frames")
                             if self.rendering else None)

        # loop state, written by the loop thread, read by the diagnostics timer
        self.counts = {"blocks": 0, "images": 0, "markers": 0, "truth": 0}
        self.error = ""
        self.lag_resets = 0
        # wall time given up at the lag resets: at rate_factor 1 a stamp + this is the wall time
        # its sample was due (the sim clock starts on the wall clock, _loop)
        self.clock_behind_s = 0.0
        self.saturated: set[str] = set()
        self.last_truth: dict = {}
        self._diag_last = (time.monotonic(), 0, dict(self.counts))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="rig_sim", daemon=True)
        self._thread.start()
        # diagnostics on the wall clock, whatever use_sim_time says
        self.create_timer(1.0, self.on_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        log.info(f"rig_sim: {self.p.arm} arm, {self.p.container} with {self.p.payload_mass_g:g} g at "
                 f"{self.p.payload_position}; Maestro at {self.p.maestro_port}; rendering "
                 f"{self.render_reason}; rate_factor {self.p.rate_factor:g}")

    # ------------------------------------------------------------------ fault injection
    def _setup_faults(self) -> None:
        """The rig_sim/fault/... services (rig_faults.py; docs/drivers.md "Fault injection")."""
        self.faults = rig_faults.FaultInjector(self.channel_names, self.p.block_samples)
        try:
            rig_faults.parse_channels(self.p.fault_nan_channels, self.channel_names)
        except rig_faults.FaultError as exc:
            raise ParameterError(f"parameter {exc}") from None

        def check_channels(changes):
            for change in changes:
                if change.name == "fault_nan_channels" and isinstance(change.value, str):
                    try:
                        rig_faults.parse_channels(change.value, self.channel_names)
                    except rig_faults.FaultError as exc:
                        return SetParametersResult(successful=False, reason=f"parameter {exc}")
            return SetParametersResult(successful=True)

        self.add_on_set_parameters_callback(check_channels)
        self.create_service(Trigger, "rig_sim/fault/unplug_maestro",
                            lambda _rq, rs: self._inject("unplug_maestro", rs))
        self.create_service(Trigger, "rig_sim/fault/drop_samples", lambda _rq, rs: self._inject("drop_samples", rs))
        self.create_service(Trigger, "rig_sim/fault/nan_burst", lambda _rq, rs: self._inject("nan_burst", rs))

    def _replug(self) -> None:
        """The end of an injected unplug: a new pty behind maestro_port. If that fails (the path
        was taken meanwhile) the simulation goes on without a board and the diagnostics say so."""
        try:
            self.board.replug()
        except OSError as exc:
            self.faults.replug_error = f"Maestro not replugged after the injected unplug: {exc}"
            self.get_logger().error(self.faults.replug_error)

    def _inject(self, kind: str, response):
        """One fault-injection service call: the fault's length from its parameter; the answer
        names its sample range and sim-time stamps (Fault.describe)."""
        length = self.get_parameter(FAULT_LENGTH[kind]).value
        samples = int(round(length / self.dt)) if kind == "unplug_maestro" else int(length)
        try:
            if self.error:
                raise rig_faults.FaultError(f"{kind}: {self.error}")
            fault = self.faults.request(kind, samples, self.get_parameter("fault_nan_channels").value)
        except rig_faults.FaultError as exc:
            response.success, response.message = False, str(exc)
            self.get_logger().error(f"fault injection refused: {exc}")
            return response
        response.success = True
        response.message = fault.describe(self.sim.params.epoch_ns, self.sim.dt_ns)
        self.get_logger().warning(f"fault injected: {response.message}")
        return response

    def _yaml_typed_overrides_as_text(self) -> None:
        """ROS parses `-p name:=value` as YAML: `payload_position:=+4` arrives as the integer 4
        and `render:=off` as the bool false. Take them as the documented text values ("+4",
        "off") instead of refusing the documented spelling."""
        from rclpy.parameter import Parameter

        overrides = self._parameter_overrides
        given = overrides.get("payload_position")
        if given is not None and given.type_ == Parameter.Type.INTEGER:
            overrides["payload_position"] = Parameter("payload_position", Parameter.Type.STRING,
                                                      format_bar_label(given.value))
        given = overrides.get("render")
        if given is not None and given.type_ == Parameter.Type.BOOL:
            overrides["render"] = Parameter("render", Parameter.Type.STRING, "on" if given.value else "off")

    # ------------------------------------------------------------------ Maestro -> servos
    def _on_target(self, channel: int, quarter_us: int) -> None:
        self.targets_received += 1

    def _impulse_pulse(self) -> tuple[int, float, float] | None:
        """(subroutine number, amplitude [rad], outward phase [s]) of the script's shake impulse
        when it is a pulse on the shake servo (to it, a delay, back to the rest), else None: a
        subroutine of another form is played as the board sets its channels."""
        try:
            sub = self.script.subroutine(IMPULSE_SUBROUTINE)
        except ScriptError:
            return None
        pulse = shake_pulse(sub, self.servos["shake"]) if "shake" in self.servos else None
        return None if pulse is None else (sub.number, *pulse)

    def _on_script(self, sub: Subroutine, start_s: float) -> None:
        self._script_started = (sub, start_s)   # (the emulator's thread) picked up by the loop

    def _apply_servo_commands(self) -> None:
        """The board's ramped pulses -> servo angles; a channel that is off (0) keeps its angle.

        The board script's shake impulse is the rig's own (RigSim.start_impulse, as a batch
        trial's, on sim time to the sample, from when the board's wait ends): while it plays, the
        shake servo follows it, not the board's channel.
        """
        started, self._script_started = self._script_started, None
        if started is not None and self.impulse is not None and started[0].number == self.impulse[0]:
            self.sim.start_impulse(amplitude_rad=self.impulse[1], out_s=self.impulse[2], start_s=started[1])
            self.board_impulses += 1
        pulses = self.board.positions_us()
        running = self.board.running_subroutine()
        impulse = self.impulse is not None and (self.sim.impulse_active or
                                                (running is not None and running.number == self.impulse[0]))
        angles = {name: servo.us_to_angle(pulses[servo.channel])
                  for name, servo in self.servos.items()
                  if name in SERVO_NAMES and pulses[servo.channel] > 0 and not (impulse and name == "shake")}
        if angles:
            self.sim.set_targets(**angles)

    # ------------------------------------------------------------------ loop thread
    def _loop(self) -> None:
        sim, p = self.sim, self.p
        if self.rendering:
            # the EGL/OSMesa context belongs to the thread that made it: make it here
            try:
                sim.render()
            except RenderUnavailable as exc:
                self.rendering, self.render_reason = False, f"unavailable: {exc}"
                self.get_logger().warning(f"rendering unavailable ({exc}); continuing without images")
        truth_every = max(1, int(round(1.0 / (p.truth_rate_hz * self.dt))))
        next_truth = sim.sample
        pending: list[np.ndarray] = []
        pending_first = sim.sample
        pending_n = 0
        # The sim clock starts here, after the renderer's start-up: at rate_factor 1 the stamp of
        # a sample is the wall time it is due (until a lag reset), so that a subscriber can time
        # the camera path from the stamps (bench/bench_camera.py). Whole ms, the anchor to match.
        now_ns, anchor_wall, anchor_sample = time.time_ns(), time.monotonic(), sim.sample
        sim.params.epoch_ns = (now_ns // 1_000_000) * 1_000_000 - anchor_sample * sim.dt_ns
        anchor_wall -= (now_ns % 1_000_000) * 1e-9
        self._publish_clock()
        try:
            while not self._stop.is_set():
                for board in self.faults.step(sim.sample, pending_first + (p.block_samples if pending_n else 0)):
                    if board == "unplug":
                        self.board.unplug()
                    else:
                        self._replug()
                self._apply_servo_commands()
                n = min(p.clock_period_ms, p.block_samples - pending_n)
                out = sim.step(n, render=self.rendering)
                pending.append(out.gauges)
                pending_n += n
                if pending_n == p.block_samples:
                    for first, data in self.faults.apply(pending_first, np.concatenate(pending)):
                        self._publish_block(first, data)
                    pending, pending_first, pending_n = [], sim.sample, 0
                for frame in out.frames:
                    if frame.image is None:
                        self._publish_frame(frame)   # no image: nothing heavy to hand over
                    elif not self.frame_worker.put(frame, self._stop):
                        break   # stopping while the worker is behind
                if sim.sample >= next_truth:
                    self._publish_truth()
                    next_truth += truth_every
                self._publish_clock()
                if p.rate_factor > 0:
                    target = anchor_wall + (sim.sample - anchor_sample) * self.dt / p.rate_factor
                    delay = target - time.monotonic()
                    if delay > 0:
                        self._stop.wait(delay)
                    elif delay < -1e-3 * p.max_catch_up_ms:
                        # behind (overloaded machine): resume pacing from now instead of bursting
                        # to catch up; sample indices stay continuous
                        anchor_wall, anchor_sample = time.monotonic(), sim.sample
                        self.lag_resets += 1
                        self.clock_behind_s -= delay
        except Exception as exc:  # report in diagnostics, keep the node up
            if self._stop.is_set() or not self.context.ok():
                return  # shutting down (Ctrl-C / SIGTERM): publishers are gone, nothing is wrong
            self.error = f"simulation stopped: {type(exc).__name__}: {exc}"
            self.get_logger().error(self.error)
        finally:
            sim.close()  # the renderer is closed by the thread that owns its context
            if self.frame_worker is not None:
                try:
                    self.frame_worker.close()   # publishes the frames still queued
                except Exception:
                    pass   # shutting down: reported already, or the publishers are gone

    def _publish_clock(self) -> None:
        self.clock_pub.publish(ClockMsg(clock=stamp(self.sim.stamp_ns)))

    def _publish_block(self, first: int, data: np.ndarray) -> None:
        msg = SensorBlock(channel_names=self.channel_names, sample_rate_hz=1.0 / self.dt,
                          first_sample_index=first, num_samples=data.shape[0], unit="V")
        msg.header.stamp = stamp(self.sim.params.epoch_ns + first * self.sim.dt_ns)
        msg.header.frame_id = self.frames["bending/raw"]
        msg.data = pack(data)
        self.block_pub.publish(msg)
        self.counts["blocks"] += 1
        sat = np.flatnonzero(np.abs(data).max(axis=0) >= self.range_v)
        if sat.size:
            self.saturated.update(self.channel_names[i] for i in sat)

    def _publish_frame(self, frame) -> None:
        bgr = None if frame.image is None else cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR)
        if self.p.track_markers and bgr is not None:
            # tracked before the image is published: the markers are what the graph waits for
            t0 = time.perf_counter()
            xy, visible = self.tracker.update(detect_markers(bgr, self.detector))
            self._track_s.append(time.perf_counter() - t0)
            self._publish_markers(frame, self.tracker.ids, xy.ravel().tolist(), visible.tolist())
        elif self.p.bypass_tracker:
            self._publish_markers(frame, self.marker_ids, frame.xy.astype(float).tolist(), frame.visible.tolist())
        if self.image_pub is not None and bgr is not None:
            img = Image(height=bgr.shape[0], width=bgr.shape[1], encoding="bgr8", is_bigendian=0,
                        step=bgr.shape[1] * 3)
            img.header.stamp = stamp(frame.stamp_ns)
            img.header.frame_id = self.frames["camera/image_raw"]
            data = array.array("B")   # array.array: rclpy takes it without a per-element check
            data.frombytes(memoryview(bgr).cast("B"))
            img.data = data
            self.image_pub.publish(img)
            self.counts["images"] += 1

    def _publish_markers(self, frame, ids: list, xy: list, visible: list) -> None:
        """One MarkerFrame; frame_index is the camera's (sim) frame index, so a gap would show."""
        msg = MarkerFrame(frame_index=frame.frame_index, marker_ids=ids, xy=xy, visible=visible)
        msg.header.stamp = stamp(frame.stamp_ns)
        msg.header.frame_id = self.frames["camera/markers"]
        self.marker_pub.publish(msg)
        self.counts["markers"] += 1

    def _publish_truth(self) -> None:
        t = self.sim.truth()
        com = t["com_world"]
        msg = SimTruth(container=t["container"], payload_mass_g=float(t["payload_mass_g"]), label=t["label"],
                       com_world=Point(x=float(com[0]), y=float(com[1]), z=float(com[2])),
                       tilt_deg=float(t["tilt_deg"]),
                       grasp_cell=float(t["grasp_cell"]) if t["container"] == "bar" else math.nan)
        msg.header.stamp = stamp(t["stamp_ns"])
        msg.header.frame_id = self.frames["sim/truth"]
        self.truth_pub.publish(msg)
        self.counts["truth"] += 1
        self.last_truth = t

    # ------------------------------------------------------------------ diagnostics
    def on_diagnostics(self) -> None:
        now, sample = time.monotonic(), self.sim.sample
        last_wall, last_sample, last_counts = self._diag_last
        counts = dict(self.counts)
        self._diag_last = (now, sample, counts)
        wall = max(now - last_wall, 1e-9)
        rtf = (sample - last_sample) * self.dt / wall
        rates = {k: (counts[k] - last_counts[k]) / wall for k in counts}
        sat, self.saturated = sorted(self.saturated), set()
        board_errors = decode_errors(self.board.errors)   # peek; servo_driver's query clears them
        # the emulator logs every command for tests; bound it in a long-running sim
        if len(self.board.received) > 20_000:
            del self.board.received[:-1000]
            del self.board.received_at[:-1000]
        slow = self.p.rate_factor > 0 and rtf < 0.9 * self.p.rate_factor
        unplugged = self.faults.unplugged_until
        if self.faults.replug_error and not self.error:
            self.error = self.faults.replug_error
        clock = self.clock_pub.topic_name
        other_clocks = self.count_publishers(clock) - 1
        markers = self.marker_pub.topic_name if self.marker_pub is not None else ""
        other_markers = self.count_publishers(markers) - 1 if markers else 0
        track_s, self._track_s = self._track_s, []
        queue_peak, queue_wait_s = self.frame_worker.stats() if self.frame_worker is not None else (0, 0.0)
        if self.error:
            level, message = "error", self.error
        elif self.board.internal_error:
            level, message = "error", f"the simulated Maestro failed handling a command: {self.board.internal_error}"
        elif other_markers > 0:
            # two sources of camera/markers interleave their frame indices: the windows break
            level = "error"
            source = "track_markers" if self.p.track_markers else "bypass_tracker"
            message = (f"{other_markers} other publisher(s) of {markers}: camera_tracker as well? rig_sim "
                       f"publishes the markers itself ({source}); run one of the two")
        elif other_clocks > 0:
            # two simulated rigs on one /clock: every use_sim_time node sees both times
            level = "error"
            message = (f"{other_clocks} other publisher(s) of {clock}: another simulated rig or a "
                       "player? give each rig its own clock (s2l-graph sim_graph namespace:=/rig2 "
                       "clock_topic:=/rig2/clock)")
        elif slow or sat or board_errors or unplugged or (self.p.render != "off" and not self.rendering):
            level = "warn"
            message = "; ".join(x for x in (
                f"Maestro unplugged (fault injection) until sample {unplugged}" if unplugged else "",
                f"slower than requested (real-time factor {rtf:.2f} < {self.p.rate_factor:g})" if slow else "",
                "saturated: " + ", ".join(sat) if sat else "",
                "Maestro errors: " + ", ".join(board_errors) if board_errors else "",
                f"rendering {self.render_reason}" if self.p.render != "off" and not self.rendering else "") if x)
        else:
            level, message = "ok", "running"
        t = self.last_truth
        self.diag_pub.publish(diagnostic_array(self, diagnostic_status(
            status_name(self, "simulation"), self.p.maestro_port, level, message,
            {"real_time_factor": f"{rtf:.3f}", "rate_factor": self.p.rate_factor,
             "sim_time_s": f"{sample * self.dt:.3f}", "next_sample_index": sample,
             "block_rate_hz": f"{rates['blocks']:.1f}", "image_rate_hz": f"{rates['images']:.1f}",
             "marker_rate_hz": f"{rates['markers']:.1f}", "truth_rate_hz": f"{rates['truth']:.1f}",
             "rendering": self.render_reason,
             "markers": ("tracked" if self.p.track_markers else "projected truth" if self.p.bypass_tracker
                         else "not published"),
             "track_ms_mean": f"{1e3 * float(np.mean(track_s)):.2f}" if track_s else "",
             "track_ms_max": f"{1e3 * max(track_s):.2f}" if track_s else "",
             "other_marker_publishers": other_markers,
             "frame_queue_peak": queue_peak, "frame_queue_wait_ms": f"{1e3 * queue_wait_s:.1f}",
             "blocks_published": counts["blocks"], "images_published": counts["images"],
             "markers_published": counts["markers"], "truth_published": counts["truth"],
             "lag_resets": self.lag_resets, "clock_behind_wall_ms": f"{1e3 * self.clock_behind_s:.1f}",
             "last_shake_out_ms": f"{1e3 * self.sim.last_shake_out_s:.0f}",
             "board_impulses": self.board_impulses,
             "saturated_channels": ",".join(sat),
             "maestro_targets": self.targets_received, "maestro_errors": ",".join(board_errors),
             "holding": t.get("holding", False), "label": t.get("label", ""),
             "grasp_cell": t.get("grasp_cell", ""), "tilt_deg": f"{t.get('tilt_deg', math.nan):.2f}",
             "grasps_clamped_to_bar_end": self.sim.grasp_clamped, "clock_topic": clock,
             "other_clock_publishers": other_clocks, "faults_injected": len(self.faults.faults),
             "fault_unplugs": self.faults.counts["unplugs"], "maestro_plugged": unplugged is None,
             "fault_samples_dropped": self.faults.counts["samples_dropped"],
             "fault_nan_samples": self.faults.counts["nan_samples"]})))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.board.unplug()


def main(args=None):
    return run_node(RigSimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

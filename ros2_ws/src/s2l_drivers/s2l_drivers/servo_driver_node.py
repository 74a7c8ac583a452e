"""servo_driver: JointTrajectory commands -> Pololu Maestro over pyserial -> JointState.

Subscribes servo/command (trajectory_msgs/JointTrajectory, played with its timing; a new
trajectory replaces the running one) and publishes two sensor_msgs/JointState streams with the
joints `shake, bend_left, bend_right, gripper` [rad]: servo/state the read-back positions (the
board's ramped pulses; nothing is published while the board does not answer) and
servo/commanded the commanded ones (the trajectory's current targets). Targets outside the
servo map's limits are clamped with a warning. A missing or unplugged port is a diagnostic and a
retry with backoff, never a crash; nothing stale is replayed after a reconnect. The shake
impulse is timed by the board (board_impulse): a trajectory that commands what the board
script's `shake_impulse` subroutine plays (config/maestro_script.txt) is handed to the board as
it arrives ("Restart Script at Subroutine with Parameter": the ms left to its stamped start,
which the board waits) instead of streamed, so neither its start nor its 70 ms outward phase
depends on this process being scheduled; a board that does not run the script gets the impulse
streamed, with an error that says how to fix it. The bus
diagnostics are published at 1 Hz and at once when the connection is lost or made (the
sequencer aborts a trial whose motions the board did not get). Names are relative:
/s2l/servo/... in the default namespace.

    ros2 run s2l_drivers servo_driver --ros-args -p port:=/dev/ttyACM0
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from s2l_common.diagnostics import RateMeter, diagnostic_array, diagnostic_status, status_name
from s2l_common.node_main import run_node
from s2l_common.params import Param, ParameterError, ParamSchema
from s2l_common.topics import DIAGNOSTICS, qos_profile

from .maestro_script import IMPULSE_SUBROUTINE, PULSE_TOL_Q, ScriptError, load_script, trajectory_matches
from .servo_bus import ServoBus, TrajectoryPlayer
from .servo_map import ServoMapError, load_servo_map

PARAMS = ParamSchema(
    Param("port", "/dev/ttyACM0", "serial device of the Maestro's command port (or the simulated "
          "rig's pseudo-terminal path)", read_only=True,
          # an empty path would only ever be retried as "cannot open": say what to give instead
          check=lambda v: None if v.strip() else "give the Maestro's serial device, e.g. "
                                                 "-p port:=/dev/ttyACM0 (or rig_sim's maestro_port)"),
    Param("servo_map", "", "servo map YAML (empty: the package's config/servo_map.yaml)", read_only=True),
    Param("state_rate_hz", 50.0, "rate of servo/state and servo/commanded", min=1.0, max=500.0, read_only=True),
    Param("control_rate_hz", 100.0, "rate at which trajectory targets are sent", min=1.0, max=1000.0,
          read_only=True),
    Param("read_timeout_s", 0.05, "serial read timeout", min=0.001, max=2.0, read_only=True),
    Param("read_attempts", 10, "read timeouts a query waits for its answer before the board counts as "
          "lost (writes time out after read_timeout_s x read_attempts)", min=1, max=100, read_only=True),
    Param("reconnect_min_s", 0.2, "first reconnect delay (doubles up to reconnect_max_s)", min=0.01, max=60.0),
    Param("reconnect_max_s", 5.0, "longest reconnect delay", min=0.01, max=600.0),
    Param("board_impulse", True, "let the board time the shake impulse: a trajectory that matches the board "
          f"script's '{IMPULSE_SUBROUTINE}' subroutine is started on the board instead of streamed (false: "
          "stream every trajectory)", read_only=True),
    Param("board_script", "", "the Maestro script loaded on the board (empty: the package's "
          "config/maestro_script.txt)", read_only=True),
)


class ServoDriver(Node):
    def __init__(self):
        super().__init__("servo_driver")
        self.p = PARAMS.declare(self)
        try:
            servos = load_servo_map(self.p.servo_map or None)
        except ServoMapError as exc:
            raise ParameterError(f"parameter 'servo_map': {exc}") from None
        clock = lambda: self.get_clock().now().nanoseconds * 1e-9  # noqa: E731 - sim time aware
        self.bus = ServoBus(servos, self.p.port, timeout_s=self.p.read_timeout_s, read_attempts=self.p.read_attempts,
                            min_backoff_s=self.p.reconnect_min_s, max_backoff_s=self.p.reconnect_max_s,
                            log=self.get_logger().warning)
        self.player = TrajectoryPlayer()
        self._now = clock
        self.impulse = None      # the board script's shake impulse subroutine (board_impulse)
        if self.p.board_impulse:
            try:
                self.impulse = load_script(self.p.board_script or None).subroutine(IMPULSE_SUBROUTINE)
            except ScriptError as exc:
                raise ParameterError(f"parameter 'board_script': {exc} (or board_impulse:=false to stream "
                                     "the impulse)") from None
            by_channel = {s.channel: n for n, s in servos.items()}
            unmapped = sorted(self.impulse.channels() - set(by_channel))
            if unmapped:
                raise ParameterError(f"parameter 'board_script': subroutine {IMPULSE_SUBROUTINE} sets channel(s) "
                                     f"{unmapped}, which the servo map does not have")
            if not self.impulse.waits:
                raise ParameterError(f"parameter 'board_script': subroutine {IMPULSE_SUBROUTINE} must start with "
                                     "`delay` (it is started with the ms to wait to the trajectory's start)")
            self._impulse_servos = {by_channel[c] for c in self.impulse.channels()}
            self._impulse_final_q = {by_channel[c]: self.impulse.target_at(c, self.impulse.duration_s)
                                     for c in self.impulse.channels()}
        self._board_until: float | None = None  # the board plays a matched trajectory until then
        self.board_impulses = self.board_impulse_failures = 0
        self.state_pub = self.create_publisher(JointState, "servo/state", qos_profile("servo/state"))
        self.commanded_pub = self.create_publisher(JointState, "servo/commanded", qos_profile("servo/commanded"))
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.name))
        self.create_subscription(JointTrajectory, "servo/command", self.on_command, qos_profile("servo/command"))
        self.state_rate = RateMeter(clock)
        self.create_timer(1.0 / self.p.control_rate_hz, self.on_control)
        self.create_timer(1.0 / self.p.state_rate_hz, self.on_state)
        self.create_timer(1.0, self.on_diagnostics)
        self._reported_connected: bool | None = None
        self.late_trajectories, self.late_max_ms = 0, 0.0
        self._last_control: float | None = None
        self.control_gap_max_ms = 0.0
        self.bus.ensure_connected()
        self.get_logger().info(f"servo_driver on {self.p.port}: {', '.join(servos)}")

    def on_command(self, msg: JointTrajectory) -> None:
        times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points]
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        now = self._now()
        start = stamp if stamp > 0 else now
        late = now - start
        if stamp > 0 and late > 0:
            # stamped ahead by the sequencer (MOTION_LEAD_S): arriving after its start, the
            # trajectory's first part is skipped and the motion is not the one commanded
            self.late_trajectories += 1
            self.late_max_ms = max(self.late_max_ms, 1e3 * late)
            self.get_logger().warning(f"servo/command arrived {1e3 * late:.0f} ms after its start: its first "
                                      f"{1e3 * late:.0f} ms are skipped", throttle_duration_sec=1.0)
        names, points = list(msg.joint_names), [list(p.positions) for p in msg.points]
        initial = dict(self.bus.commanded)
        try:
            self.player.load(names, times, points, start, initial)
        except ValueError as exc:
            self.get_logger().error(f"rejected servo/command: {exc}")
            return
        if self.bus.board_owned:
            self.bus.release_board(stop=True)   # the new trajectory replaces the one the board plays
        self._board_until = None
        # (the wait is the parameter's 14 bits of ms: a trajectory stamped over 16 s ahead is streamed)
        if self.impulse is not None and start - now <= 0x3FFF / 1e3 and trajectory_matches(
                self.impulse, self.bus.servos, names, times, points, initial):
            self._start_board_impulse(start, now)
        self.on_control()

    def _start_board_impulse(self, start: float, now: float) -> None:
        """Hand the matched trajectory to the board now: it waits to ``start``, then plays it."""
        sub = self.impulse
        wait_ms = max(0, round(1e3 * (start - now)))   # a late trajectory: at once (late_trajectories)
        if self.bus.start_subroutine(sub.number, self._impulse_servos, self._impulse_final_q, wait_ms):
            self.board_impulses += 1
            self._board_until = now + wait_ms / 1e3 + sub.duration_s
            return
        if self.bus.connected:   # (disconnected: the trajectory is dropped, as any other)
            self.board_impulse_failures += 1
            self.get_logger().error(
                f"the board did not run its script's {sub.name} (subroutine {sub.number}): the shake impulse is "
                f"streamed from the host instead, its timing at the mercy of this process. Upload "
                f"{self.impulse_source()} to the Maestro (Maestro Control Center, Script tab), or set "
                "board_impulse:=false", throttle_duration_sec=5.0)

    def _commanded_as_script_left(self) -> bool:
        return all(abs(self.bus.servos[n].quarter_us(self.bus.commanded[n]) - q) <= PULSE_TOL_Q
                   for n, q in self._impulse_final_q.items())

    def impulse_source(self) -> str:
        return self.p.board_script or "config/maestro_script.txt"

    def on_control(self) -> None:
        now = self._now()
        if self.player.active and self._last_control:   # (0: no /clock yet under use_sim_time)
            # the longest wait between two control updates while a trajectory plays: a starved
            # loop holds a target too long and reshapes a fast motion such as the shake
            self.control_gap_max_ms = max(self.control_gap_max_ms, 1e3 * (now - self._last_control))
        self._last_control = now
        target = self.player.sample(now)
        if target is not None:
            for warning in self.bus.set_angles(target):
                self.get_logger().warning(warning, throttle_duration_sec=1.0)
        if self.bus.board_owned and self._board_until is not None and now >= self._board_until \
                and self._commanded_as_script_left():
            # the script has quit and the trajectory has come to what it left its servos at:
            # only now are they the host's again (a target sampled just before the script's end
            # would otherwise go out after it, as a second, late shake)
            self.bus.release_board()
            self._board_until = None
        if not self.bus.send() and self.player.active:
            # Disconnected: drop the running trajectory instead of replaying it late.
            self.player.cancel()
            self.get_logger().warning("trajectory dropped: Maestro not connected")
        self._report_connection_change()

    def _report_connection_change(self) -> None:
        """Diagnostics at once when the bus was lost or made, not at the next 1 Hz report."""
        if self.bus.stats.connected != self._reported_connected:
            self.on_diagnostics()

    def on_state(self) -> None:
        """Publish the commanded positions, and the read-back ones when the board answered."""
        stamp = self.get_clock().now().to_msg()
        names = list(self.bus.servos)
        commanded = JointState(name=names, position=[float(self.bus.commanded[n]) for n in names])
        commanded.header.stamp = stamp
        self.commanded_pub.publish(commanded)
        readback = self.bus.read()
        if readback:
            state = JointState(name=names, position=[float(readback[n]) for n in names])
            state.header.stamp = stamp
            self.state_pub.publish(state)
            self.state_rate.tick()
        self._report_connection_change()

    def on_diagnostics(self) -> None:
        s = self.bus.stats
        errors = self.bus.poll_errors()
        self._reported_connected = s.connected
        level = "ok" if s.connected and not errors else ("error" if not s.connected else "warn")
        message = ("connected" if s.connected else f"disconnected: {s.last_error}") + \
                  (f"; board errors: {', '.join(errors)}" if errors else "")
        if self.board_impulse_failures:
            level = "error" if level == "error" else "warn"
            message += (f"; {self.board_impulse_failures} shake impulse(s) streamed: the board did not run "
                        f"its script's {IMPULSE_SUBROUTINE} (upload {self.impulse_source()})")
        self.diag_pub.publish(diagnostic_array(self, diagnostic_status(
            status_name(self, "bus"), self.p.port, level, message,
            {"state_rate_hz": f"{self.state_rate.rate():.1f}", "connects": s.connects,
             "serial_errors": s.serial_errors, "timeouts": s.timeouts, "clamped": s.clamped,
             "targets_sent": s.targets_sent, "slow_answers": s.slow_answers, "connected": s.connected,
             "late_trajectories": self.late_trajectories, "late_max_ms": f"{self.late_max_ms:.1f}",
             "control_gap_max_ms": f"{self.control_gap_max_ms:.1f}",
             "board_impulse": self.impulse is not None, "board_impulses": self.board_impulses,
             "board_impulse_failures": self.board_impulse_failures,
             "node": self.get_fully_qualified_name()})))

    def close(self) -> None:
        self.bus.close()


def main(args=None):
    return run_node(ServoDriver, args)


if __name__ == "__main__":
    raise SystemExit(main())

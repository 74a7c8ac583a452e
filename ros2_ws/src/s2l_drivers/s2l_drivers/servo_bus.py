"""The servo side of the rig without ROS: Maestro connection with reconnect/backoff, clamped
targets, read-back, error polling, and trajectory playback.

`servo_driver` (the node) is a thin wrapper: it feeds JointTrajectory points into
`TrajectoryPlayer`, calls `ServoBus.send()` on a control timer and `ServoBus.read()` on the state
timer, and publishes what these return plus `ServoBus.stats` as diagnostics.
"""
from __future__ import annotations

import bisect
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from .maestro import MaestroClient, MaestroTimeout, decode_errors
from .servo_map import Servo


@dataclass
class BusStats:
    connected: bool = False
    connects: int = 0
    serial_errors: int = 0
    timeouts: int = 0
    clamped: int = 0
    board_errors: list = field(default_factory=list)
    last_error: str = ""
    targets_sent: int = 0
    slow_answers: int = 0      # queries answered only after more than one read timeout


class PatientReads:
    """A serial port whose ``read(n)`` waits up to ``attempts`` read timeouts for a slow answer.

    One late answer is not a lost board: giving up after a single timeout would tear the
    connection down (and drop the running trajectory) whenever the board, or the simulated rig's
    emulator on a loaded machine, answers a little late; and an answer read after giving up
    would be taken for the next query's. The late bytes are read by the query they belong to.
    """

    def __init__(self, port, attempts: int, on_slow: Callable[[], None] = lambda: None):
        self.port = port
        self.attempts = max(1, int(attempts))
        self._on_slow = on_slow

    def read(self, n: int) -> bytes:
        data = self.port.read(n)
        tries = 1
        while len(data) < n and tries < self.attempts:
            data += self.port.read(n - len(data))
            tries += 1
        if tries > 1 and len(data) == n:
            self._on_slow()
        return data

    def __getattr__(self, name):   # write, close, reset_input_buffer, ...: the port's own
        return getattr(self.port, name)


class ServoBus:
    """One Maestro board behind a serial port path.

    All I/O failures are caught: the bus marks itself disconnected, records the reason, and
    `ensure_connected()` retries with exponential backoff (min_backoff .. max_backoff seconds).
    After a reconnect nothing stale is replayed: targets not sent while disconnected are dropped,
    and the next `send()` carries only the newest values. A query counts as unanswered (the board
    lost) only after `read_attempts` read timeouts of `timeout_s` (writes time out after as long).
    """

    def __init__(self, servos: dict[str, Servo], port_path: str, timeout_s: float = 0.05,
                 min_backoff_s: float = 0.2, max_backoff_s: float = 5.0,
                 open_port: Callable | None = None, log: Callable[[str], None] = print,
                 clock: Callable[[], float] = time.monotonic, read_attempts: int = 10):
        self.servos = servos
        self.port_path = port_path
        self.timeout_s = timeout_s
        self.read_attempts = max(1, int(read_attempts))
        self.min_backoff_s, self.max_backoff_s = min_backoff_s, max_backoff_s
        self._open_port = open_port or self._open_serial
        self.log = log
        self.clock = clock
        self.stats = BusStats()
        self._port = None
        self._client: MaestroClient | None = None
        self._backoff = min_backoff_s
        self._next_attempt = 0.0
        self._last_sent_q: dict[str, int] = {}
        self.commanded: dict[str, float] = {n: s.us_to_angle(s.neutral_us) for n, s in servos.items()}
        #: servos the board's script is driving: send() leaves them to it
        self.board_owned: set[str] = set()

    def _open_serial(self, path: str):
        import serial  # pyserial

        return serial.Serial(path, baudrate=115200, timeout=self.timeout_s,
                             write_timeout=self.timeout_s * self.read_attempts)

    # --- connection -------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._client is not None

    def ensure_connected(self) -> bool:
        if self._client is not None:
            return True
        now = self.clock()
        if now < self._next_attempt:
            return False
        try:
            self._port = self._open_port(self.port_path)
            client = MaestroClient(PatientReads(self._port, self.read_attempts, self._count_slow))
            client.get_errors()           # a real round trip proves the board is there
            for servo in self.servos.values():
                client.set_speed(servo.channel, servo.speed)
                client.set_acceleration(servo.channel, servo.accel)
        except Exception as exc:  # any open/IO failure means "not connected yet"
            self._fail(f"cannot open Maestro at {self.port_path}: {exc}", now)
            return False
        self._client = client
        self._backoff = self.min_backoff_s
        self._last_sent_q.clear()       # resend current targets once; never replay old ones
        self.stats.connected = True
        self.stats.connects += 1
        self.log(f"Maestro connected at {self.port_path}" + (" (reconnected)" if self.stats.connects > 1 else ""))
        return True

    def _count_slow(self) -> None:
        self.stats.slow_answers += 1

    def _fail(self, reason: str, now: float | None = None) -> None:
        now = self.clock() if now is None else now
        if self._client is not None or reason != self.stats.last_error:
            self.log(reason + f"; retrying in {self._backoff:.1f} s")
        self.stats.last_error = reason
        self.stats.connected = False
        self._client = None
        self.board_owned = set()   # whatever the script did, the host commands all after a reconnect
        if self._port is not None:
            try:
                self._port.close()
            except Exception:  # the port is already broken
                pass
            self._port = None
        self._next_attempt = now + self._backoff
        self._backoff = min(self._backoff * 2, self.max_backoff_s)

    def close(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            except Exception:
                pass
        self._port = self._client = None
        self.stats.connected = False

    # --- commands ---------------------------------------------------------------------
    def set_angles(self, angles: dict[str, float]) -> list[str]:
        """Update commanded angles (rad); returns warnings for clamped values or unknown names."""
        warnings = []
        for name, angle in angles.items():
            servo = self.servos.get(name)
            if servo is None:
                warnings.append(f"unknown servo '{name}' ignored (known: {', '.join(self.servos)})")
                continue
            us, clamped = servo.angle_to_us(angle)
            if clamped:
                self.stats.clamped += 1
                warnings.append(f"{name}: {angle:.3f} rad is outside [{servo.min_angle:.3f}, "
                                f"{servo.max_angle:.3f}] -> clamped to {us:.0f} us")
            self.commanded[name] = servo.us_to_angle(us)
        return warnings

    def send(self) -> bool:
        """Send every commanded target that differs from what the board last got (except the
        servos the board's script drives)."""
        if not self.ensure_connected():
            return False
        try:
            for name, angle in self.commanded.items():
                if name in self.board_owned:
                    continue
                servo = self.servos[name]
                q = servo.quarter_us(angle)
                if self._last_sent_q.get(name) != q:
                    self._client.set_target(servo.channel, q)
                    self._last_sent_q[name] = q
                    self.stats.targets_sent += 1
        except Exception as exc:  # serial write failed: unplugged
            self.stats.serial_errors += 1
            self._fail(f"Maestro write failed: {exc}")
            return False
        return True

    def read(self) -> dict[str, float] | None:
        """Read-back angles (the board's ramped pulse), or None when not connected."""
        if not self.ensure_connected():
            return None
        try:
            return {name: servo.us_to_angle(self._client.get_position(servo.channel) / 4.0)
                    for name, servo in self.servos.items()}
        except MaestroTimeout as exc:
            self.stats.timeouts += 1
            self._fail(str(exc))
        except Exception as exc:
            self.stats.serial_errors += 1
            self._fail(f"Maestro read failed: {exc}")
        return None

    def start_subroutine(self, number: int, servos: set[str], final_q: dict[str, int],
                         parameter: int | None = None) -> bool:
        """Start the board's script at subroutine ``number`` (with ``parameter`` on its stack when
        given), which drives ``servos``.

        Until release_board(), send() leaves those servos to the script; ``final_q`` is what the
        subroutine leaves them at (so that nothing is resent for them afterwards).

        Returns:
            True when the board runs it (Get Script Status); False when it is not connected or
            the script did not start (no script on the board, no such subroutine): the servos
            are then the host's again.
        """
        if not self.ensure_connected():
            return False
        try:
            self._client.restart_script(number, parameter)
            running = self._client.script_running()
        except MaestroTimeout as exc:
            self.stats.timeouts += 1
            self._fail(str(exc))
            return False
        except Exception as exc:
            self.stats.serial_errors += 1
            self._fail(f"Maestro script start failed: {exc}")
            return False
        if running:
            self.board_owned = set(servos)
            self._last_sent_q.update(final_q)
        return running

    def release_board(self, stop: bool = False) -> None:
        """The script's servos are the host's again; ``stop`` also stops the script (a new
        trajectory replaces the one the board plays)."""
        if stop and self.board_owned and self._client is not None:
            try:
                self._client.stop_script()
            except Exception as exc:
                self.stats.serial_errors += 1
                self._fail(f"Maestro write failed: {exc}")
        if stop:
            for name in self.board_owned:
                self._last_sent_q.pop(name, None)   # resend the host's target now
        self.board_owned = set()

    def poll_errors(self) -> list[str]:
        """The board's error bits (reading clears them) as text."""
        if self._client is None:
            return []
        try:
            errors = decode_errors(self._client.get_errors())
        except Exception as exc:
            self.stats.serial_errors += 1
            self._fail(f"Maestro error query failed: {exc}")
            return []
        self.stats.board_errors = errors
        return errors


class TrajectoryPlayer:
    """Plays one joint trajectory (times relative to its start) by linear interpolation.

    A new trajectory replaces the running one, as ROS trajectory controllers do. Joints not in
    the trajectory keep their commanded value.
    """

    def __init__(self):
        self.joint_names: list[str] = []
        self.times: list[float] = []
        self.points: list[list[float]] = []
        self.initial: list[float] = []
        self.start: float | None = None

    def load(self, joint_names: list[str], times: list[float], points: list[list[float]],
             start: float, initial: dict[str, float]) -> None:
        """`initial`: the commanded positions when the trajectory arrives, from which the motion
        to the first point is interpolated (its time_from_start is when to reach it)."""
        if not times or len(times) != len(points) or any(len(p) != len(joint_names) for p in points):
            raise ValueError("trajectory needs at least one point, each with a position per joint name")
        if any(b < a for a, b in zip(times, times[1:])) or times[0] < 0:
            raise ValueError("trajectory times must be >= 0 and must not decrease")
        self.joint_names, self.times, self.points, self.start = list(joint_names), list(times), points, start
        self.initial = [initial.get(n, p) for n, p in zip(joint_names, points[0])]

    @property
    def active(self) -> bool:
        return self.start is not None

    def cancel(self) -> None:
        self.start = None

    def sample(self, now: float) -> dict[str, float] | None:
        """Positions at `now`; after the last point's time it is returned and playback ends."""
        if self.start is None or now < self.start:
            return None    # not started yet (trajectories are stamped ahead): hold
        t = now - self.start
        i = bisect.bisect_right(self.times, t)
        if i >= len(self.times):
            self.start = None
            return dict(zip(self.joint_names, self.points[-1]))
        prev_t, prev = (self.times[i - 1], self.points[i - 1]) if i > 0 else (0.0, self.initial)
        nxt_t, nxt = self.times[i], self.points[i]
        a = (t - prev_t) / (nxt_t - prev_t) if nxt_t > prev_t else 1.0
        return {n: p0 + a * (p1 - p0) for n, p0, p1 in zip(self.joint_names, prev, nxt)}

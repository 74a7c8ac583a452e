"""Pololu Maestro compact serial protocol: encoding, a pyserial client, and a board emulator.

Compact protocol commands used here (Maestro User's Guide, "Serial Servo Commands"):

    0x84 ch lo hi   Set Target        target in quarter-microseconds (0.25 us), 7-bit lo/hi
    0x87 ch lo hi   Set Speed         0.25 us per 10 ms (0 = unlimited)
    0x89 ch lo hi   Set Acceleration  0.25 us per 10 ms per 80 ms (0 = unlimited)
    0x90 ch         Get Position   -> 2 bytes, quarter-microseconds, little endian
    0x93            Get Moving State -> 1 byte, 1 while any servo is still ramping
    0xA1            Get Errors     -> 2 bytes of error bits (reading clears them)
    0xA4            Stop Script
    0xA7 sub        Restart Script at Subroutine (subroutines numbered in definition order)
    0xA8 sub lo hi  Restart Script at Subroutine with Parameter (0..16383 on the stack)
    0xAE            Get Script Status -> 1 byte, 0 while the script runs, 1 when stopped

Hobby servos (MG996R, MG90S) report nothing back: "position" is the board's own ramped pulse
width, which is what the real rig can read back too.

`MaestroEmulator` is a virtual board on a Linux pseudo-terminal: the simulated rig exposes it so
that the real `servo_driver` drives the simulated arm through pyserial exactly as it drives the
board. It ramps targets with the board's speed/acceleration semantics and reports to a callback;
given the board's script (maestro_script.py) it runs a subroutine started over serial on its
own clock, as the board does.
"""
from __future__ import annotations

import errno
import os
import secrets
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass

from .maestro_script import MaestroScript, Subroutine

SET_TARGET = 0x84
SET_SPEED = 0x87
SET_ACCELERATION = 0x89
GET_POSITION = 0x90
GET_MOVING_STATE = 0x93
GET_ERRORS = 0xA1
STOP_SCRIPT = 0xA4
RESTART_SCRIPT_AT_SUBROUTINE = 0xA7
RESTART_SCRIPT_WITH_PARAMETER = 0xA8
GET_SCRIPT_STATUS = 0xAE

ERROR_BITS = {
    0: "serial signal error",
    1: "serial overrun error",
    2: "serial buffer full",
    3: "serial CRC error",
    4: "serial protocol error",
    5: "serial timeout",
    6: "script stack error",
    7: "script call stack error",
    8: "script program counter error",
}
# Largest value the 14-bit compact-protocol data field can carry.
MAX_14BIT = 0x3FFF


def _split14(value: int) -> bytes:
    if not 0 <= value <= MAX_14BIT:
        raise ValueError(f"value {value} does not fit the 14-bit Maestro data field (0..{MAX_14BIT})")
    return bytes((value & 0x7F, (value >> 7) & 0x7F))


def encode_set_target(channel: int, quarter_us: int) -> bytes:
    return bytes((SET_TARGET, channel)) + _split14(quarter_us)


def encode_set_speed(channel: int, speed: int) -> bytes:
    return bytes((SET_SPEED, channel)) + _split14(speed)


def encode_set_acceleration(channel: int, accel: int) -> bytes:
    return bytes((SET_ACCELERATION, channel)) + _split14(accel)


def encode_get_position(channel: int) -> bytes:
    return bytes((GET_POSITION, channel))


def encode_restart_script(subroutine: int, parameter: int | None = None) -> bytes:
    """Restart Script at Subroutine, with a parameter (0xA8) when one is given."""
    if not 0 <= subroutine <= 0x7F:
        raise ValueError(f"subroutine number {subroutine} does not fit the 7-bit data byte (0..127)")
    if parameter is None:
        return bytes((RESTART_SCRIPT_AT_SUBROUTINE, subroutine))
    return bytes((RESTART_SCRIPT_WITH_PARAMETER, subroutine)) + _split14(parameter)


def decode_errors(bits: int) -> list[str]:
    return [text for bit, text in ERROR_BITS.items() if bits & (1 << bit)]


class MaestroTimeout(IOError):
    """The board did not answer a query in time (unplugged, wrong port, wrong protocol mode)."""


class MaestroClient:
    """Blocking compact-protocol client on an open pyserial port (or any object with
    write/read/reset_input_buffer). Thread-safe per instance."""

    def __init__(self, port):
        self.port = port
        self._lock = threading.Lock()

    def _query(self, request: bytes, nbytes: int) -> bytes:
        with self._lock:
            self.port.write(request)
            data = self.port.read(nbytes)
        if len(data) != nbytes:
            raise MaestroTimeout(f"Maestro did not answer 0x{request[0]:02X} "
                                 f"({len(data)} of {nbytes} bytes before the timeout)")
        return data

    def set_target(self, channel: int, quarter_us: int) -> None:
        with self._lock:
            self.port.write(encode_set_target(channel, quarter_us))

    def set_speed(self, channel: int, speed: int) -> None:
        with self._lock:
            self.port.write(encode_set_speed(channel, speed))

    def set_acceleration(self, channel: int, accel: int) -> None:
        with self._lock:
            self.port.write(encode_set_acceleration(channel, accel))

    def get_position(self, channel: int) -> int:
        lo, hi = self._query(encode_get_position(channel), 2)
        return lo | (hi << 8)

    def get_moving_state(self) -> bool:
        return self._query(bytes((GET_MOVING_STATE,)), 1)[0] != 0

    def get_errors(self) -> int:
        lo, hi = self._query(bytes((GET_ERRORS,)), 2)
        return lo | (hi << 8)

    def restart_script(self, subroutine: int, parameter: int | None = None) -> None:
        with self._lock:
            self.port.write(encode_restart_script(subroutine, parameter))

    def stop_script(self) -> None:
        with self._lock:
            self.port.write(bytes((STOP_SCRIPT,)))

    def script_running(self) -> bool:
        return self._query(bytes((GET_SCRIPT_STATUS,)), 1)[0] == 0


@dataclass
class _Channel:
    target: int = 0          # quarter-us; 0 = off (no pulses), as on the board
    position: float = 0.0    # quarter-us, ramped
    velocity: float = 0.0    # quarter-us per 10 ms
    speed: int = 0
    accel: int = 0


#: Where Linux puts the slave sides of pseudo-terminals: a symlink pointing here is an emulator's.
PTY_DIR = "/dev/pts/"


class PortPathError(FileExistsError):
    """The emulator's path is taken by something it did not create (a file, a folder, a link
    elsewhere): it is never replaced; the message names the path and what is there."""


def _what_is_at(path: str) -> str:
    if os.path.islink(path):
        return f"a symlink to {os.readlink(path)}"
    return "a directory" if os.path.isdir(path) else "a regular file" if os.path.isfile(path) else "a special file"


class MaestroEmulator:
    """A virtual Maestro on a pseudo-terminal.

    `path` is a stable symlink to the pty's slave side (like /dev/ttyACM0); `unplug()` closes the
    pty (the driver sees an I/O error, like a pulled USB cable) and `replug()` opens a new one
    behind the same path. `on_target(channel, quarter_us)` is called for every Set Target;
    `positions()` gives the ramped pulse widths for the simulation to follow.

    Only an emulator's own link is ever replaced or removed at `path`: a symlink into /dev/pts
    (this one's, or one left by an emulator that was killed). Anything else there (a regular
    file, a folder, a link elsewhere such as a real board's udev name) raises `PortPathError`
    and is left as it is; `unplug()` removes the link only while it still points to this
    emulator's pty.

    `script` is the board's stored script: "Restart Script at Subroutine" (with Parameter) runs
    one of its subroutines, whose Set Targets take effect at their times on `script_clock`
    (seconds; monotonic time by default, the simulated rig gives its sim time) when the positions
    are next read or ramped; a subroutine that starts by waiting for its parameter
    (`Subroutine.waits`) waits that many ms first. `on_script(subroutine, start_s)` is called as
    it is started, with the script-clock time its events count from. A subroutine number the
    script does not have, or any without a script, is the board's "script program counter
    error"; a waiting subroutine started without a parameter its "script stack error".
    """

    def __init__(self, path: str, channels: int = 6, on_target: Callable[[int, int], None] | None = None,
                 initial_us: dict[int, float] | None = None, script: MaestroScript | None = None,
                 on_script: Callable[[Subroutine, float], None] | None = None,
                 script_clock: Callable[[], float] = time.monotonic):
        self.path = path
        self.script = script
        self.on_script = on_script
        self.script_clock = script_clock
        self._running: Subroutine | None = None   # the subroutine the script runs, if any
        self._script_t0 = 0.0
        self._script_next = 0                      # its next event
        self.channels = [_Channel() for _ in range(channels)]
        for ch, us in (initial_us or {}).items():
            self.channels[ch].target = int(round(us * 4))
            self.channels[ch].position = float(self.channels[ch].target)
        self.on_target = on_target
        self.errors = 0
        #: the last exception a command's handling (or a callback) raised: the board keeps answering
        self.internal_error = ""
        self.received: list[bytes] = []   # every complete command, for tests and benchmarks
        self.received_at: list[float] = []
        self._lock = threading.Lock()
        self._master: int | None = None
        self._slave: int | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._last_ramp = time.monotonic()
        self._pty_name: str | None = None   # the slave side `path` points to while plugged
        self.replug()

    # --- pty lifecycle ----------------------------------------------------------------
    def _check_path(self) -> None:
        """Refuse a `path` taken by anything but an emulator's pty link."""
        if os.path.lexists(self.path) and not (os.path.islink(self.path)
                                               and os.readlink(self.path).startswith(PTY_DIR)):
            raise PortPathError(f"{self.path} exists and is {_what_is_at(self.path)}, not a Maestro "
                                "emulator's pseudo-terminal link; not replacing it: choose another path")

    def replug(self) -> None:
        """Open a new pty and point `path` at it (a no-op while plugged).

        Raises:
            PortPathError: `path` is taken by something else than an emulator's link.
        """
        if self._master is not None:
            return
        self._check_path()
        master, slave = os.openpty()
        tty.setraw(master)
        tty.setraw(slave)
        name = os.ttyname(slave)
        # the new link is made under a name no one else uses, then renamed over `path` (atomic:
        # a driver opening `path` sees the old link or the new one, never none)
        folder, base = os.path.split(os.path.abspath(self.path))
        tmp = os.path.join(folder, f".{base}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
        try:
            os.symlink(name, tmp)
            self._check_path()   # again: the pty took a moment
            os.replace(tmp, self.path)
        except BaseException:
            if os.path.lexists(tmp):
                os.unlink(tmp)   # ours: made just above
            os.close(master)
            os.close(slave)
            raise
        self._master, self._slave, self._pty_name = master, slave, name
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name="maestro-emulator", daemon=True)
        self._thread.start()

    def unplug(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = self._thread = None
        # only our own link: whatever took the path since (another emulator's link, a file) stays
        if self._pty_name is not None and os.path.islink(self.path) and os.readlink(self.path) == self._pty_name:
            os.unlink(self.path)
        self._pty_name = None

    close = unplug

    # --- board model --------------------------------------------------------------------
    def running_subroutine(self) -> Subroutine | None:
        """The subroutine the script runs now (until its quit, on the script clock), if any."""
        with self._lock:
            self._run_script()
            return self._running

    def script_running(self) -> bool:
        return self.running_subroutine() is not None

    def _run_script(self) -> None:
        """Apply the running subroutine's Set Targets that are due (with the lock held)."""
        sub = self._running
        if sub is None:
            return
        t = self.script_clock() - self._script_t0
        while self._script_next < len(sub.events) and sub.events[self._script_next].t_s <= t + 1e-9:
            e = sub.events[self._script_next]
            if e.channel < len(self.channels):
                self.channels[e.channel].target = e.quarter_us
            self._script_next += 1
        if self._script_next >= len(sub.events) and t + 1e-9 >= sub.duration_s:
            self._running = None   # quit

    def ramp(self, now: float | None = None) -> None:
        """Advance the ramped positions to `now` (monotonic seconds)."""
        now = time.monotonic() if now is None else now
        with self._lock:
            self._run_script()
            steps = (now - self._last_ramp) / 0.01  # the board's units are per 10 ms
            self._last_ramp = now
            if steps <= 0:
                return
            for ch in self.channels:
                if ch.target == 0:
                    continue
                error = ch.target - ch.position
                if ch.speed == 0 and ch.accel == 0:
                    ch.position = float(ch.target)
                    ch.velocity = 0.0
                    continue
                vmax = ch.speed if ch.speed else float("inf")
                if ch.accel:
                    # accel is per 10 ms per 80 ms: velocity change per 10 ms step = accel / 8
                    dv = ch.accel / 8.0 * steps
                    stop_dist = ch.velocity ** 2 / (2 * ch.accel / 8.0) if ch.velocity else 0.0
                    want = vmax if abs(error) > stop_dist else 0.0
                    ch.velocity = min(want, ch.velocity + dv) if want > ch.velocity else max(want, ch.velocity - dv)
                    ch.velocity = max(ch.velocity, ch.accel / 8.0)  # never stall short of the target
                else:
                    ch.velocity = vmax
                move = min(abs(error), ch.velocity * steps)
                ch.position += move if error > 0 else -move
                if ch.position == ch.target:
                    ch.velocity = 0.0

    def positions_us(self) -> list[float]:
        self.ramp()
        with self._lock:
            return [ch.position / 4.0 for ch in self.channels]

    def moving(self) -> bool:
        self.ramp()
        with self._lock:
            return any(ch.target and ch.position != ch.target for ch in self.channels)

    def _handle(self, cmd: bytes) -> bytes:
        op = cmd[0]
        self.received.append(cmd)
        self.received_at.append(time.monotonic())
        if op in (SET_TARGET, SET_SPEED, SET_ACCELERATION):
            ch, value = cmd[1], cmd[2] | (cmd[3] << 7)
            if ch >= len(self.channels):
                self.errors |= 1 << 4  # protocol error, as the board flags it
                return b""
            self.ramp()
            with self._lock:
                if op == SET_TARGET:
                    self.channels[ch].target = value
                elif op == SET_SPEED:
                    self.channels[ch].speed = value
                else:
                    self.channels[ch].accel = value
            if op == SET_TARGET and self.on_target is not None:
                self.on_target(ch, value)
            return b""
        if op == GET_POSITION:
            ch = cmd[1]
            if ch >= len(self.channels):
                self.errors |= 1 << 4
                return b""
            self.ramp()
            with self._lock:
                pos = int(round(self.channels[ch].position))
            return bytes((pos & 0xFF, (pos >> 8) & 0xFF))
        if op == GET_MOVING_STATE:
            return bytes((1 if self.moving() else 0,))
        if op == GET_ERRORS:
            bits, self.errors = self.errors, 0
            return bytes((bits & 0xFF, (bits >> 8) & 0xFF))
        if op in (RESTART_SCRIPT_AT_SUBROUTINE, RESTART_SCRIPT_WITH_PARAMETER):
            sub = self.script.by_number(cmd[1]) if self.script is not None else None
            parameter = cmd[2] | (cmd[3] << 7) if op == RESTART_SCRIPT_WITH_PARAMETER else None
            with self._lock:
                self._running = None
                if sub is None:
                    self.errors |= 1 << 8   # script program counter error: no such subroutine
                    return b""
                if sub.waits and parameter is None:
                    self.errors |= 1 << 6   # script stack error: its delay finds nothing to wait
                    return b""
                wait = parameter / 1000.0 if sub.waits else 0.0
                self._running = sub
                self._script_t0, self._script_next = self.script_clock() + wait, 0
                start = self._script_t0
                self._run_script()           # targets due now are set at once
            if self.on_script is not None:
                self.on_script(sub, start)
            return b""
        if op == STOP_SCRIPT:
            with self._lock:
                self._running = None
            return b""
        if op == GET_SCRIPT_STATUS:
            return bytes((0 if self.script_running() else 1,))
        self.errors |= 1 << 4
        return b""

    @staticmethod
    def _length(op: int) -> int:
        return {SET_TARGET: 4, SET_SPEED: 4, SET_ACCELERATION: 4, GET_POSITION: 2,
                GET_MOVING_STATE: 1, GET_ERRORS: 1, RESTART_SCRIPT_AT_SUBROUTINE: 2,
                RESTART_SCRIPT_WITH_PARAMETER: 4}.get(op, 1)

    def _serve(self) -> None:
        master = self._master
        buf = b""
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([master], [], [], 0.05)
                if not ready:
                    continue
                chunk = os.read(master, 4096)
            except OSError as exc:
                if exc.errno in (errno.EIO, errno.EBADF):
                    return
                raise
            buf += chunk
            while buf:
                if buf[0] < 0x80:      # stray data byte: the board flags a protocol error
                    self.errors |= 1 << 4
                    buf = buf[1:]
                    continue
                n = self._length(buf[0])
                if len(buf) < n:
                    break
                cmd, buf = buf[:n], buf[n:]
                try:
                    reply = self._handle(cmd)
                except Exception as exc:   # a callback's bug must not silence the board
                    self.internal_error = f"0x{cmd[0]:02X}: {type(exc).__name__}: {exc}"
                    reply = b""
                if reply:
                    try:
                        os.write(master, reply)
                    except OSError:
                        return

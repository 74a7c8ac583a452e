"""The Maestro's own script: the shake impulse timed by the board, not by the host (ROS-free).

The fixed impulse is +14 deg on the shake servo for 70 ms, then back. Streamed from the host,
the return command leaves when the host's control loop next runs: on a loaded machine 15-60 ms
late, and a longer outward phase is a different shake (docs/simulation.md, "Live and generated
trials"). The Maestro runs a stored script on its own clock, so `servo_driver` starts the impulse
as a script subroutine ("Restart Script at Subroutine", 0xA7) at the trajectory's start instead;
the real board and the simulated rig's emulator run the same file (config/maestro_script.txt,
uploaded to the real board with the Maestro Control Center's Script tab).

The subroutine starts with ``delay`` of the parameter it is started with ("Restart Script at
Subroutine with Parameter", 0xA8): servo_driver sends it as soon as the trajectory arrives (the
sequencer stamps motions 50 ms ahead) with the milliseconds left to the stamped start, so the
board, not the host's next timer tick, waits for SHAKE_START too.

This module reads the part of the Maestro script language the impulse needs: ``sub NAME``,
integer literals, ``servo`` (value channel --), ``delay`` (ms --) and ``quit``, with ``#``
comments; anything else is refused with the line that has it. Each subroutine becomes a timed
list of Set Target events (`Subroutine.events`, from after its parameter wait when it starts
with one), numbered in the order they are defined, as the board numbers them.

Example::

    script = load_script()                       # the package's config/maestro_script.txt
    sub = script.subroutine("shake_impulse")
    sub.number, sub.events                       # 0, (ScriptEvent(0.0, 0, 6622), ...)
"""
from __future__ import annotations

import pathlib
from collections.abc import Sequence
from dataclasses import dataclass

from s2l_common.paths import package_file

from .servo_map import Servo

#: the subroutine servo_driver starts for the shake impulse
IMPULSE_SUBROUTINE = "shake_impulse"

#: a host trajectory matches a subroutine when, sampled every ms, its pulse is within this many
#: quarter-microseconds of the script's everywhere but within TIME_TOL_S of a script step
PULSE_TOL_Q = 4
TIME_TOL_S = 0.0015


class ScriptError(ValueError):
    """The script file is missing or uses what the emulator and the driver cannot follow; the
    message names the file and line."""


@dataclass(frozen=True)
class ScriptEvent:
    t_s: float          #: from the subroutine's start [s]
    channel: int
    quarter_us: int     #: Set Target value (0.25 us units)


@dataclass(frozen=True)
class Subroutine:
    name: str
    number: int                      #: what "Restart Script at Subroutine" sends (definition order)
    events: tuple[ScriptEvent, ...]
    duration_s: float                #: from the start (after the parameter wait) to its quit
    waits: bool = False              #: starts with `delay` of its parameter (started with 0xA8)

    def channels(self) -> set[int]:
        """The channels the subroutine sets."""
        return {e.channel for e in self.events}

    def target_at(self, channel: int, t_s: float) -> int | None:
        """The channel's target the subroutine has set by ``t_s`` (None before its first)."""
        value = None
        for e in self.events:
            if e.channel == channel and e.t_s <= t_s + 1e-12:
                value = e.quarter_us
        return value

    def step_times(self, channel: int) -> list[float]:
        """When the subroutine changes the channel's target."""
        return [e.t_s for e in self.events if e.channel == channel]


@dataclass(frozen=True)
class MaestroScript:
    source: str
    subroutines: tuple[Subroutine, ...]

    def subroutine(self, name: str) -> Subroutine:
        """The subroutine called ``name`` (case-insensitive, as the board's compiler).

        Raises:
            ScriptError: the script has none of that name.
        """
        for sub in self.subroutines:
            if sub.name == name.lower():
                return sub
        have = ", ".join(s.name for s in self.subroutines) or "none"
        raise ScriptError(f"{self.source}: no subroutine '{name}' (it has: {have})")

    def by_number(self, number: int) -> Subroutine | None:
        return self.subroutines[number] if 0 <= number < len(self.subroutines) else None


def parse_script(text: str, source: str = "<script>") -> MaestroScript:
    """Read a Maestro script of ``sub``, integers, ``servo``, ``delay`` and ``quit``.

    Args:
        text: the script.
        source: its name in error messages.

    Returns:
        The subroutines with their timed Set Target events.

    Raises:
        ScriptError: an unsupported word, a stack underflow, a channel or target out of range,
            a subroutine without ``quit`` or a name defined twice; the message names the line.
    """
    subs: list[Subroutine] = []
    name: str | None = None
    stack: list[int] = []
    events: list[ScriptEvent] = []
    t_ms = 0
    ended = True
    waits = first = False

    def finish(line_no: int) -> None:
        if name is not None and not ended:
            raise ScriptError(f"{source}, line {line_no}: subroutine '{name}' does not end with quit (a subroutine "
                              "started over serial has nowhere to return to)")

    for line_no, raw in enumerate(text.splitlines(), 1):
        for word in raw.split("#", 1)[0].split():
            w = word.lower()
            where = f"{source}, line {line_no}"
            if w == "sub":
                finish(line_no)
                name, stack, events, t_ms, ended, waits = "", [], [], 0, False, False
                continue
            if name == "":                      # the word after `sub`
                if any(s.name == w for s in subs):
                    raise ScriptError(f"{where}: subroutine '{w}' is defined twice")
                name, first = w, True
                continue
            if first and w == "delay":          # delay of the parameter it was started with
                first, waits = False, True
                continue
            first = False
            if name is None:                    # top level (runs at power-up): only quit
                if w != "quit":
                    raise ScriptError(f"{where}: '{word}' outside a subroutine; only 'quit' belongs there")
                continue
            if ended:
                raise ScriptError(f"{where}: '{word}' after quit in subroutine '{name}' never runs")
            if w.lstrip("-").isdigit():
                stack.append(int(w))
            elif w == "servo":
                if len(stack) < 2:
                    raise ScriptError(f"{where}: servo needs a target and a channel on the stack")
                channel, value = stack.pop(), stack.pop()
                if not 0 <= channel <= 23 or not 0 <= value <= 0x3FFF:
                    raise ScriptError(f"{where}: servo {value} on channel {channel} is out of range")
                events.append(ScriptEvent(t_ms / 1000.0, channel, value))
            elif w == "delay":
                if not stack or stack[-1] < 0:
                    raise ScriptError(f"{where}: delay needs a time in ms >= 0 on the stack")
                t_ms += stack.pop()
            elif w == "quit":
                subs.append(Subroutine(name, len(subs), tuple(events), t_ms / 1000.0, waits))
                ended = True
            else:
                raise ScriptError(f"{where}: '{word}' is not supported here (sub, numbers, servo, delay, quit)")
    finish(len(text.splitlines()))
    if name == "":
        raise ScriptError(f"{source}: 'sub' without a name at the end")
    return MaestroScript(source, tuple(subs))


def default_script_path() -> pathlib.Path:
    """config/maestro_script.txt from the installed share dir, or the source tree."""
    return package_file("s2l_drivers", "config/maestro_script.txt", pathlib.Path(__file__).resolve().parents[1])


def load_script(path=None) -> MaestroScript:
    """Read a script file (default: the package's config/maestro_script.txt).

    Raises:
        ScriptError: the file is missing or invalid (see parse_script).
    """
    path = pathlib.Path(path) if path else default_script_path()
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScriptError(f"Maestro script {path}: {exc.strerror or exc}") from None
    return parse_script(text, str(path))


def shake_pulse(sub: Subroutine, servo: Servo) -> tuple[float, float] | None:
    """(amplitude [rad], outward phase [s]) when the subroutine is a pulse on ``servo``: its
    target at once, then, after a delay, back to 0 rad; else None."""
    ev = sub.events
    if (len(ev) != 2 or {e.channel for e in ev} != {servo.channel} or ev[0].t_s != 0.0
            or abs(servo.us_to_angle(ev[1].quarter_us / 4.0)) > 1e-3):
        return None
    return servo.us_to_angle(ev[0].quarter_us / 4.0), ev[1].t_s


def trajectory_matches(sub: Subroutine, servos: dict[str, Servo], joint_names: Sequence[str],
                       times: Sequence[float], points: Sequence[Sequence[float]],
                       initial: dict[str, float]) -> bool:
    """Whether a host trajectory commands what the subroutine plays, so the board may play it.

    The trajectory's joints on the subroutine's channels, sampled every ms (interpolated as
    servo_driver plays it, from ``initial``), must be within PULSE_TOL_Q of the script's targets
    except within TIME_TOL_S of a script step, and end on the script's last targets; every other
    joint in it must hold still (the board plays only the script's channels).

    Args:
        sub: the subroutine.
        servos: the servo map (channels, and the Set Target value of an angle).
        joint_names, times, points: the trajectory (times from its start).
        initial: the commanded positions when it arrives.

    Returns:
        True when the trajectory is the subroutine's motion.
    """
    if not times or len(points) != len(times):
        return False
    chans = sub.channels()
    mine = {n: i for i, n in enumerate(joint_names) if n in servos and servos[n].channel in chans}
    if {servos[n].channel for n in mine} != chans or times[-1] + TIME_TOL_S < sub.duration_s:
        return False
    for i, n in enumerate(joint_names):
        if n not in mine and any(abs(p[i] - points[0][i]) > 1e-9 for p in points):
            return False
    for n, i in mine.items():
        ch, servo = servos[n].channel, servos[n]
        steps = sub.step_times(ch)
        prof = [initial.get(n, points[0][i])] + [p[i] for p in points]
        tt = [0.0] + list(times)
        for k in range(int(times[-1] * 1000) + 1):
            t = k / 1000.0
            if any(abs(t - s) <= TIME_TOL_S for s in steps):
                continue
            want = sub.target_at(ch, t)
            if want is None:
                continue
            if abs(servo.quarter_us(_interp(tt, prof, t)) - want) > PULSE_TOL_Q:
                return False
        if abs(servo.quarter_us(prof[-1]) - sub.target_at(ch, sub.duration_s)) > PULSE_TOL_Q:
            return False
    return True


def _interp(times: list[float], values: list[float], t: float) -> float:
    """Piecewise-linear value at t (times start at 0 and do not decrease)."""
    for j in range(1, len(times)):
        if t <= times[j]:
            span = times[j] - times[j - 1]
            a = 1.0 if span <= 0 else (t - times[j - 1]) / span
            return values[j - 1] + a * (values[j] - values[j - 1])
    return values[-1]

"""The board-timed shake impulse without ROS: the Maestro script file, the script commands on the
wire (a real pseudo-terminal and pyserial), the emulator running a subroutine on its own clock,
and ServoBus leaving the script's servos to the board."""
from __future__ import annotations

import pytest

from s2l_drivers.maestro import (
    GET_SCRIPT_STATUS,
    RESTART_SCRIPT_WITH_PARAMETER,
    SET_TARGET,
    MaestroEmulator,
    decode_errors,
    encode_restart_script,
)
from s2l_drivers.maestro_script import IMPULSE_SUBROUTINE, ScriptError, load_script, parse_script, trajectory_matches
from s2l_drivers.servo_bus import ServoBus
from s2l_drivers.servo_map import load_servo_map
from s2l_tasks.primitives import load_primitives


@pytest.fixture
def servos():
    return load_servo_map()


@pytest.fixture
def impulse():
    return load_script().subroutine(IMPULSE_SUBROUTINE)


class SimClock:
    """A script clock the test advances (as rig_sim's sim time)."""

    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _sync(bus) -> None:
    """Wait until the board has handled everything written so far (a query is answered in order)."""
    bus._client.get_moving_state()


def _matches(sub, servos, names, times, points, initial=None):
    initial = initial or {n: s.us_to_angle(s.neutral_us) for n, s in servos.items()}
    return trajectory_matches(sub, servos, names, times, points, initial)


def test_the_shipped_script_is_the_primitives_shake(servos, impulse):
    """config/maestro_script.txt plays what config/primitives.yaml's shake commands: +0.2443 rad
    for 70 ms on the shake channel, then neutral (as the board numbers it: subroutine 0)."""
    assert impulse.number == 0 and impulse.duration_s == pytest.approx(0.07) and impulse.waits
    shake = servos["shake"]
    assert [(e.t_s, e.channel) for e in impulse.events] == [(0.0, shake.channel), (0.07, shake.channel)]
    assert shake.us_to_angle(impulse.events[0].quarter_us / 4) == pytest.approx(0.2443, abs=2e-4)
    assert shake.us_to_angle(impulse.events[1].quarter_us / 4) == pytest.approx(0.0, abs=1e-9)
    names, times, points = load_primitives().motion("SHAKE").trajectory({})
    assert _matches(impulse, servos, names, times, points)


@pytest.mark.parametrize("change, why", [
    (lambda t, p: ([0.0, 0.09, 0.0901, 0.2], p), "a 90 ms outward phase"),
    (lambda t, p: (t, [[0.3], [0.3], [0.0], [0.0]]), "another amplitude"),
    (lambda t, p: (t, [[0.2443], [0.2443], [0.1], [0.1]]), "another end"),
    (lambda t, p: ([0.0, 0.03], [[0.2443], [0.0]]), "too short"),
])
def test_a_trajectory_the_script_does_not_play_is_not_matched(servos, impulse, change, why):
    names, times, points = load_primitives().motion("SHAKE").trajectory({})
    times, points = change(list(times), [list(p) for p in points])
    assert not _matches(impulse, servos, names, times, points), why


def test_a_trajectory_that_also_moves_another_servo_is_not_matched(servos, impulse):
    names = ["shake", "gripper"]
    times = [0.0, 0.07, 0.0701, 0.2]
    held = [[0.2443, 1.2], [0.2443, 1.2], [0.0, 1.2], [0.0, 1.2]]
    assert _matches(impulse, servos, names, times, held)         # the gripper holds: the board may play it
    moving = [[0.2443, 1.2], [0.2443, 1.1], [0.0, 1.0], [0.0, 1.0]]
    assert not _matches(impulse, servos, names, times, moving)
    names, times, points = load_primitives().motion("STANDBY").trajectory({})
    assert not _matches(impulse, servos, names, times, points)


@pytest.mark.parametrize("text, says", [
    ("sub a\n 6000 0 servo\n", "line 2: subroutine 'a' does not end with quit"),
    ("sub a\n 6000 0 servo\n return\n", "line 3: 'return' is not supported"),
    ("sub a\n 0 servo\n quit\n", "line 2: servo needs a target and a channel"),
    ("sub a\n quit\nsub A\n quit\n", "line 3: subroutine 'a' is defined twice"),
    ("6000 0 servo\n", "line 1: '6000' outside a subroutine"),
    ("sub a\n 70000 0 servo\n quit\n", "out of range"),
    ("sub a\n quit\n 6000 0 servo\n", "after quit"),
])
def test_a_script_the_driver_cannot_follow_is_refused_naming_the_line(text, says):
    with pytest.raises(ScriptError, match=says):
        parse_script(text, "board.txt")


def test_only_a_first_delay_takes_the_parameter():
    (sub,) = parse_script("sub a\n delay 10 delay 6000 0 servo quit\n").subroutines
    assert sub.waits and sub.events[0].t_s == pytest.approx(0.01)
    (sub,) = parse_script("sub a\n 5 delay 6000 0 servo quit\n").subroutines
    assert not sub.waits and sub.events[0].t_s == pytest.approx(0.005)
    with pytest.raises(ScriptError, match="delay needs a time"):
        parse_script("sub a\n 6000 0 servo delay quit\n")


def test_a_missing_script_or_subroutine_names_the_file(tmp_path):
    with pytest.raises(ScriptError, match="nope.txt"):
        load_script(tmp_path / "nope.txt")
    (tmp_path / "s.txt").write_text("quit\nsub other\n 10 delay\n quit\n")
    with pytest.raises(ScriptError, match="no subroutine 'shake_impulse' .*has: other"):
        load_script(tmp_path / "s.txt").subroutine(IMPULSE_SUBROUTINE)


def test_the_emulator_runs_a_subroutine_on_its_script_clock(tmp_path, servos):
    """Started over the wire, the subroutine's targets take effect at their times on the board's
    clock, whatever the host does meanwhile; Get Script Status says when it has quit."""
    clock, started = SimClock(), []
    board = MaestroEmulator(str(tmp_path / "tty"), script=load_script(), script_clock=clock,
                            on_script=lambda sub, t0: started.append((sub, t0)))
    bus = ServoBus(servos, board.path)
    try:
        assert bus.ensure_connected()
        client = bus._client
        client.set_target(0, 6000)
        clock.t = 1.0
        client.restart_script(0, 48)                   # wait 48 ms, then the impulse
        assert client.script_running()
        assert [(s.name, t0) for s, t0 in started] == [(IMPULSE_SUBROUTINE, pytest.approx(1.048))]
        clock.t = 1.047
        assert client.get_position(0) == 6000          # still waiting
        clock.t = 1.048
        assert client.get_position(0) == 6622
        clock.t = 1.117
        assert client.get_position(0) == 6622 and client.script_running()
        clock.t = 1.118
        assert client.get_position(0) == 6000 and not client.script_running()
        # a subroutine the script does not have, or the waiting one without its wait: stopped,
        # and the board's error bits say why
        client.restart_script(5)
        assert not client.script_running()
        assert "script program counter error" in decode_errors(client.get_errors())
        client.restart_script(0)
        assert not client.script_running()
        assert "script stack error" in decode_errors(client.get_errors())
        assert [c[0] for c in board.received if c[0] in (RESTART_SCRIPT_WITH_PARAMETER, GET_SCRIPT_STATUS)][:2] == \
            [RESTART_SCRIPT_WITH_PARAMETER, GET_SCRIPT_STATUS]
        assert encode_restart_script(0) == bytes((0xA7, 0x00))
        assert encode_restart_script(0, 200) == bytes((0xA8, 0x00, 200 & 0x7F, 200 >> 7))
        with pytest.raises(ValueError):
            encode_restart_script(128)
    finally:
        bus.close()
        board.unplug()


def test_the_bus_leaves_the_scripts_servos_to_the_board(tmp_path, servos, impulse):
    clock = SimClock()
    board = MaestroEmulator(str(tmp_path / "tty"), script=load_script(), script_clock=clock)
    bus = ServoBus(servos, board.path)
    try:
        assert bus.ensure_connected() and bus.send()
        _sync(bus)
        n = len(board.received)
        assert bus.start_subroutine(impulse.number, {"shake"}, {"shake": 6000}, parameter=0)
        bus.set_angles({"shake": 0.2443, "gripper": 0.6})
        assert bus.send()
        _sync(bus)
        sent = [(c[1], c[2] | c[3] << 7) for c in board.received[n:] if c[0] == SET_TARGET]
        assert sent and all(ch != servos["shake"].channel for ch, _ in sent), sent   # the gripper only
        clock.t = 0.08
        bus.set_angles({"shake": 0.0})
        bus.release_board()
        m = len(board.received)
        assert bus.send()
        _sync(bus)
        assert not [c for c in board.received[m:] if c[0] == SET_TARGET], "resent what the script left"
    finally:
        bus.close()
        board.unplug()


def test_a_board_without_the_script_gives_the_servos_back_to_the_host(tmp_path, servos):
    board = MaestroEmulator(str(tmp_path / "tty"))          # no script stored
    bus = ServoBus(servos, board.path)
    try:
        assert bus.ensure_connected()
        assert not bus.start_subroutine(0, {"shake"}, {"shake": 6000}, parameter=40)
        assert bus.board_owned == set() and bus.connected
        bus.set_angles({"shake": 0.2443})
        n = len(board.received)
        assert bus.send()
        _sync(bus)
        assert any(c[0] == SET_TARGET and c[1] == 0 for c in board.received[n:])
    finally:
        bus.close()
        board.unplug()


def test_time_is_what_the_board_plays_not_when_it_is_asked(tmp_path):
    """The outward phase is the script's 70 ms on its clock, even when the host's next look at
    the board comes 60 ms late (a starved control loop): nothing from the host ends it."""
    clock = SimClock()
    board = MaestroEmulator(str(tmp_path / "tty"), script=load_script(), script_clock=clock)
    try:
        board._handle(encode_restart_script(0, 0))
        for t in (0.0, 0.035, 0.069):
            clock.t = t
            assert board.positions_us()[0] == pytest.approx(6622 / 4)
        clock.t = 0.13
        assert board.positions_us()[0] == pytest.approx(1500.0) and board.running_subroutine() is None
    finally:
        board.unplug()


def test_a_failing_callback_does_not_silence_the_board(tmp_path, servos):
    """A callback that raises is recorded (rig_sim reports it as an error); the board answers on."""
    def broken(sub, t0):
        raise RuntimeError("boom")
    board = MaestroEmulator(str(tmp_path / "tty"), script=load_script(), on_script=broken)
    bus = ServoBus(servos, board.path)
    try:
        assert bus.ensure_connected()
        bus._client.restart_script(0, 10)
        assert bus._client.get_errors() == 0        # still answering
        assert board.internal_error == "0xA8: RuntimeError: boom"
    finally:
        bus.close()
        board.unplug()

"""ServoBus + the Maestro emulator over a real pseudo-terminal and pyserial: the bytes on the
wire, clamping, read-back, and reconnect after the pty closes and reopens."""
from __future__ import annotations

import time

import pytest

from s2l_drivers.maestro import (
    GET_ERRORS,
    GET_POSITION,
    SET_ACCELERATION,
    SET_SPEED,
    SET_TARGET,
    MaestroEmulator,
    encode_set_target,
)
from s2l_drivers.servo_bus import ServoBus, TrajectoryPlayer
from s2l_drivers.servo_map import ServoMapError, load_servo_map


@pytest.fixture
def board(tmp_path):
    emu = MaestroEmulator(str(tmp_path / "ttyACM0"), channels=6)
    yield emu
    emu.unplug()


@pytest.fixture
def servos():
    return load_servo_map()


def _targets(emu):
    return [(c[1], c[2] | (c[3] << 7)) for c in emu.received if c[0] == SET_TARGET]


def _wait(pred, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.005)
    return False


def test_encoding_matches_the_maestro_guide():
    # Guide example: target 1500 us = 6000 quarter-us on channel 2 -> 0x84, 0x02, 0x70, 0x2E
    assert encode_set_target(2, 6000) == bytes([0x84, 0x02, 0x70, 0x2E])
    with pytest.raises(ValueError, match="14-bit"):
        encode_set_target(0, 0x4000)


def test_connect_configures_speed_and_accel_then_sends_targets(board, servos):
    bus = ServoBus(servos, board.path)
    assert bus.ensure_connected()
    assert _wait(lambda: len(board.received) == 9)
    ops = [c[0] for c in board.received]
    assert ops[0] == GET_ERRORS
    assert ops.count(SET_SPEED) == 4 and ops.count(SET_ACCELERATION) == 4
    assert bus.set_angles({"shake": 0.0, "gripper": 1.2}) == []
    assert bus.send()
    assert _wait(lambda: len(_targets(board)) == 4)
    sent = dict(_targets(board))
    assert sent[servos["shake"].channel] == 6000            # 0 rad -> 1500 us
    assert sent[servos["gripper"].channel] == 1900 * 4      # max angle -> max_us
    # unchanged targets are not resent
    assert bus.send() and len(_targets(board)) == 4
    bus.close()


def test_out_of_range_targets_are_clamped_and_warned(board, servos):
    bus = ServoBus(servos, board.path)
    warnings = bus.set_angles({"shake": 3.0, "bend_left": -1.0, "tail": 0.0})
    assert len(warnings) == 3 and "clamped to 2000 us" in warnings[0] and "unknown servo 'tail'" in warnings[2]
    assert bus.send()
    assert _wait(lambda: len(_targets(board)) == 4)
    sent = dict(_targets(board))
    assert sent[servos["shake"].channel] == 2000 * 4
    assert sent[servos["bend_left"].channel] == 1000 * 4
    assert all(servos[n].min_us * 4 <= q <= servos[n].max_us * 4
               for n in servos for ch, q in _targets(board) if ch == servos[n].channel)
    assert bus.stats.clamped == 2
    bus.close()


def test_read_back_follows_the_board_ramp(board, servos):
    board.channels[servos["shake"].channel].speed = 0
    bus = ServoBus(servos, board.path)
    bus.set_angles({"shake": 0.5})
    bus.send()
    assert _wait(lambda: abs((bus.read() or {}).get("shake", 0) - 0.5) < 1e-3)
    assert any(c[0] == GET_POSITION for c in board.received)
    bus.close()


def test_missing_port_is_not_a_crash(tmp_path, servos):
    logs = []
    bus = ServoBus(servos, str(tmp_path / "nope"), log=logs.append)
    assert not bus.ensure_connected()
    assert bus.read() is None and not bus.send()
    assert "cannot open Maestro" in bus.stats.last_error and logs


def test_reconnect_after_unplug_replays_nothing_stale(board, servos):
    bus = ServoBus(servos, board.path, min_backoff_s=0.05, max_backoff_s=0.2)
    bus.set_angles({"shake": 0.1})
    assert bus.send()
    board.unplug()
    # writes into a closed pty fail; reads time out: either way the bus notices
    assert _wait(lambda: bus.read() is None or not bus.send(), timeout=3)
    assert not bus.connected
    for k in range(20):                      # commands while unplugged: only the last may be sent
        bus.set_angles({"shake": 0.2 + 0.01 * k})
        bus.send()
    board.received.clear()
    board.replug()
    assert _wait(lambda: bus.send() and bus.connected, timeout=5)
    assert _wait(lambda: any(c[0] == SET_TARGET for c in board.received))
    shake = [q for ch, q in _targets(board) if ch == servos["shake"].channel]
    expected = int(round(servos["shake"].angle_to_us(0.39)[0] * 4))
    assert shake == [expected], "after reconnect exactly the newest target must be sent, once"
    assert bus.stats.connects == 2
    bus.close()


def test_emulator_never_replaces_a_path_it_did_not_create(tmp_path):
    """A regular file, a folder or a link elsewhere at the emulator's path is refused and kept;
    only an emulator's link into /dev/pts (e.g. left by a killed rig_sim) is replaced."""
    import os

    taken = {"file": tmp_path / "file", "folder": tmp_path / "folder", "link": tmp_path / "link"}
    taken["file"].write_bytes(b"the user's data")
    taken["folder"].mkdir()
    (taken["folder"] / "inside").write_text("kept")
    os.symlink(taken["file"], taken["link"])
    for kind, path in taken.items():
        with pytest.raises(FileExistsError, match=f"{path} exists and is a .*not replacing it"):
            MaestroEmulator(str(path))
        assert not list(tmp_path.glob(".*.tmp")), kind      # no temporary link left behind
    assert taken["file"].read_bytes() == b"the user's data"
    assert (taken["folder"] / "inside").read_text() == "kept"
    assert os.readlink(taken["link"]) == str(taken["file"])

    stale = tmp_path / "stale"
    os.symlink("/dev/pts/999999", stale)                    # a killed emulator's link
    emu = MaestroEmulator(str(stale))
    try:
        assert os.readlink(stale) == os.ttyname(emu._slave)
        # something else takes the path while plugged: unplug leaves it alone
        os.unlink(stale)
        stale.write_text("not the emulator's")
    finally:
        emu.unplug()
    assert stale.read_text() == "not the emulator's"
    with pytest.raises(FileExistsError):
        emu.replug()
    assert stale.read_text() == "not the emulator's"


def test_trajectory_player_interpolates_and_finishes():
    player = TrajectoryPlayer()
    player.load(["shake"], [0.1, 0.3], [[0.2], [-0.2]], start=10.0, initial={"shake": 0.0})
    assert player.sample(9.95) is None, "a trajectory stamped ahead must not start early"
    assert player.sample(10.05)["shake"] == pytest.approx(0.1)
    assert player.sample(10.2)["shake"] == pytest.approx(0.0)
    assert player.sample(10.5)["shake"] == pytest.approx(-0.2)
    assert not player.active and player.sample(10.6) is None
    with pytest.raises(ValueError):
        player.load(["shake"], [0.2, 0.1], [[0.0], [0.1]], 0.0, {})


def test_bad_servo_map_names_the_problem(tmp_path):
    bad = tmp_path / "map.yaml"
    bad.write_text("servos:\n"
                   "  shake: {channel: 0, min_us: 2000, max_us: 1000, min_angle: 0, max_angle: 1, neutral_us: 1500}\n")
    with pytest.raises(ServoMapError, match="min_us < max_us"):
        load_servo_map(bad)
    with pytest.raises(ServoMapError, match="not found"):
        load_servo_map(tmp_path / "missing.yaml")


class _LatePort:
    """A port whose answers arrive `late` read timeouts after the query (a busy board/emulator)."""

    def __init__(self, late: int):
        self.late = late
        self.pending = b""
        self.wait = 0

    def write(self, data):
        if data[0] == GET_POSITION:
            self.pending, self.wait = bytes((0x70, 0x17)), self.late   # 6000 quarter-us = 1500 us
        elif data[0] == GET_ERRORS:
            self.pending, self.wait = b"\x00\x00", 0
        return len(data)

    def read(self, n):
        if self.wait:
            self.wait -= 1
            return b""          # this read timed out
        out, self.pending = self.pending[:n], self.pending[n:]
        return out

    def close(self):
        pass


@pytest.mark.parametrize("late, attempts, survives", [(1, 4, True), (3, 4, True), (4, 4, False), (1, 1, False)])
def test_a_late_answer_is_waited_for_not_taken_for_a_lost_board(servos, late, attempts, survives):
    """An answer one or a few read timeouts late is read by its own query (the board stays
    connected, no trajectory is dropped; counted in slow_answers); only a query unanswered for
    read_attempts timeouts counts as a lost board."""
    bus = ServoBus(servos, "fake", open_port=lambda _path: _LatePort(late), read_attempts=attempts)
    readback = bus.read()
    assert (readback is not None) == survives and bus.connected == survives
    if survives:
        assert all(abs(v - servos[n].us_to_angle(1500.0)) < 1e-9 for n, v in readback.items())
        assert bus.stats.slow_answers == len(servos) and bus.stats.timeouts == 0 and bus.stats.connects == 1
    else:
        assert bus.stats.timeouts == 1 and "did not answer 0x90" in bus.stats.last_error

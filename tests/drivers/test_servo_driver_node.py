"""servo_driver as its own process (the `ros2 run` executable) against the Maestro emulator's
pseudo-terminal, commanded over DDS."""
from __future__ import annotations

import math

import pytest

from ros_harness import node_diagnostics
from s2l_drivers.maestro import SET_TARGET, MaestroEmulator

pytestmark = pytest.mark.ros


def test_trajectory_reaches_the_wire_and_state_is_published(ros, tmp_path):
    from builtin_interfaces.msg import Duration
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    board = MaestroEmulator(str(tmp_path / "ttyACM0"))
    try:
        states = ros.collect(JointState, "/s2l/servo/state")
        commanded = ros.collect(JointState, "/s2l/servo/commanded")
        proc = ros.launch("s2l_drivers", "servo_driver", port=board.path)
        assert ros.spin_until(lambda: len(states) >= 5 and len(commanded) >= 5, timeout=30), ros.stop(proc)
        # read-back and commanded positions on their own topics, the same joints, no NaN
        for stream in (states, commanded):
            assert stream[-1].name == ["shake", "bend_left", "bend_right", "gripper"]
            assert all(math.isfinite(x) for m in stream for x in m.position)

        pub = ros.publisher(JointTrajectory, "/s2l/servo/command")
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout=20)
        traj = JointTrajectory(joint_names=["shake", "gripper"])
        traj.points = [JointTrajectoryPoint(positions=[0.3, 0.6], time_from_start=Duration(sec=0, nanosec=100_000_000)),
                       JointTrajectoryPoint(positions=[9.0, 0.6], time_from_start=Duration(sec=0, nanosec=300_000_000))]
        pub.publish(traj)
        shake_ch = 0
        final_q = 2000 * 4  # 9 rad is far past the limit: clamped to max_us
        assert ros.spin_until(lambda: any(c[0] == SET_TARGET and c[1] == shake_ch and (c[2] | c[3] << 7) == final_q
                                          for c in board.received), timeout=10)
        sent = [(t, c[2] | c[3] << 7) for c, t in zip(board.received, board.received_at)
                if c[0] == SET_TARGET and c[1] == shake_ch]
        ramp = [(t, q) for t, q in sent if q != 6000]   # after the neutral target at connect
        # played with its timing: intermediate targets spread over the ~110 ms until the clamp
        assert len({q for _, q in ramp}) >= 3, ramp
        assert ramp[-1][0] - ramp[0][0] > 0.05, ramp
        assert max(q for _, q in sent) <= final_q
        assert ros.spin_until(lambda: math.isclose(commanded[-1].position[0], math.pi / 4, abs_tol=1e-3), timeout=10)
        assert ros.spin_until(lambda: math.isclose(states[-1].position[0], math.pi / 4, abs_tol=1e-3), timeout=10)
        # the board goes away: the read-back stops (never NaN), the commanded positions go on
        board.unplug()
        n_state = len(states)
        n_commanded = len(commanded)
        assert ros.spin_until(lambda: len(commanded) >= n_commanded + 20, timeout=10)
        assert len(states) <= n_state + 2, "read-back published without a board"   # at most in flight
        output = ros.stop(proc)
        assert proc.returncode == 0, output
        assert "clamped" in output
    finally:
        board.unplug()


def test_bus_diagnostics_at_once_when_the_board_goes_and_comes_back(ros, tmp_path):
    """The bus status is published the moment the connection is lost or made (not only at the
    1 Hz report), with the driver's fully qualified name, "connected" and its connect count: what
    the sequencer aborts a trial on."""
    import time

    from diagnostic_msgs.msg import DiagnosticArray

    board = MaestroEmulator(str(tmp_path / "ttyACM0"))
    got = []   # (receive time, values) of servo_driver: bus

    def on_diag(msg):
        for s in msg.status:
            if s.name == "servo_driver: bus":
                got.append((time.monotonic(), {kv.key: kv.value for kv in s.values}))
    from s2l_common.topics import qos_profile
    ros.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos_profile("/diagnostics"))
    try:
        proc = ros.launch("s2l_drivers", "servo_driver", port=board.path, reconnect_min_s=0.05,
                          reconnect_max_s=0.1)
        assert ros.spin_until(lambda: got and got[-1][1]["connected"] == "True", timeout=30), ros.stop(proc)
        assert got[-1][1]["node"] == "/s2l/servo_driver" and got[-1][1]["connects"] == "1"
        ros.spin_for(0.5)
        t_unplug = time.monotonic()
        board.unplug()
        assert ros.spin_until(lambda: got[-1][1]["connected"] == "False", timeout=10), ros.stop(proc)
        lost = next(t for t, v in got if t > t_unplug and v["connected"] == "False")
        board.replug()
        t_replug = time.monotonic()
        assert ros.spin_until(lambda: got[-1][1]["connected"] == "True", timeout=10), ros.stop(proc)
        back = next((t, v) for t, v in got if t > t_replug and v["connected"] == "True")
        assert back[1]["connects"] == "2"
        # at once: well inside the 1 s between periodic reports (the reconnect backoff is 0.1 s)
        assert lost - t_unplug < 0.6 and back[0] - t_replug < 0.6, (lost - t_unplug, back[0] - t_replug)
        output = ros.stop(proc)
        assert proc.returncode == 0, output
    finally:
        board.unplug()


def test_invalid_parameter_refuses_to_start_naming_it(ros):
    proc = ros.launch("s2l_drivers", "servo_driver", state_rate_hz=0.0)
    proc.wait(timeout=30)
    out = proc.stdout.read()
    assert proc.returncode == 2
    assert "state_rate_hz" in out and "[1, 500]" in out


@pytest.mark.parametrize("params, words", [
    ({"port": "''"}, ["parameter 'port'", "/dev/ttyACM0"]),   # used to retry "cannot open ''" for ever
    ({"port": "' '"}, ["parameter 'port'", "/dev/ttyACM0"]),
    # a board script with what the driver cannot follow: its line is named
    ({"board_script": "BOARD"}, ["parameter 'board_script'", "line 5", "'return' is not supported"]),
], ids=["empty port", "blank port", "board script"])
def test_a_parameter_it_cannot_use_refuses_to_start_naming_it(ros, tmp_path, params, words):
    board = tmp_path / "board.txt"
    board.write_text("sub shake_impulse\n  delay\n  6622 0 servo\n  70 delay\n  return\n")
    params = {"port": str(tmp_path / "tty"), **{k: str(board) if v == "BOARD" else v for k, v in params.items()}}
    proc = ros.launch("s2l_drivers", "servo_driver", **params)
    try:
        proc.wait(timeout=30)
    finally:
        out = ros.stop(proc)
    assert proc.returncode == 2, out
    assert all(w in out for w in words) and "Traceback" not in out, out


def test_a_trajectory_that_arrives_after_its_start_is_reported(ros, tmp_path):
    """A trajectory stamped ahead (as the sequencer stamps them) that arrives after its start has
    its first part skipped: servo_driver says so in its log and counts it on /diagnostics, where
    it also reports the longest gap between its control updates while one played."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    board = MaestroEmulator(str(tmp_path / "ttyACM0"))
    try:
        proc, pub, bus = _driver_on(ros, board)
        assert bus()["late_trajectories"] == "0"
        traj = JointTrajectory(joint_names=["shake"])
        traj.header.stamp = (ros.node.get_clock().now() - rclpy_duration(0.3)).to_msg()   # started 0.3 s ago
        traj.points = [JointTrajectoryPoint(positions=[0.1], time_from_start=Duration(sec=0, nanosec=500_000_000))]
        pub.publish(traj)
        assert ros.spin_until(lambda: bus()["late_trajectories"] == "1", timeout=20), ros.stop(proc)
        assert float(bus()["late_max_ms"]) >= 300.0
        assert float(bus()["control_gap_max_ms"]) > 0.0    # it played the rest
        output = ros.stop(proc)
        assert "ms after its start" in output, output
    finally:
        board.unplug()


def _driver_on(ros, board):
    """servo_driver on the board's pseudo-terminal: (its process, a matched servo/command
    publisher, a reader of its latest bus diagnostics, once there are some)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from trajectory_msgs.msg import JointTrajectory

    diags = ros.collect(DiagnosticArray, "/diagnostics")
    proc = ros.launch("s2l_drivers", "servo_driver", port=board.path)
    pub = ros.publisher(JointTrajectory, "/s2l/servo/command")
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout=30), ros.stop(proc)

    def bus():
        return node_diagnostics(diags, "/s2l/servo_driver")
    assert ros.spin_until(lambda: bus() is not None, timeout=20), ros.stop(proc)
    return proc, pub, bus


def rclpy_duration(seconds: float):
    from rclpy.duration import Duration

    return Duration(nanoseconds=int(seconds * 1e9))


def _shake_primitive(stamp):
    """The sequencer's shake trajectory (config/primitives.yaml), stamped to start at ``stamp``."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from s2l_tasks.primitives import load_primitives

    names, times, points = load_primitives().motion("SHAKE").trajectory({})
    traj = JointTrajectory(joint_names=names)
    traj.header.stamp = stamp
    traj.points = [JointTrajectoryPoint(positions=p, time_from_start=Duration(sec=int(t),
                                                                             nanosec=int(round(t % 1 * 1e9))))
                   for t, p in zip(times, points)]
    return traj


@pytest.mark.parametrize("stored", [True, False], ids=["script on the board", "no script on the board"])
def test_the_shake_impulse_is_started_on_the_board_not_streamed(ros, tmp_path, stored):
    """The shake primitive's trajectory is played by the board's script (one "Restart Script at
    Subroutine with Parameter" as it arrives, with the ms to its stamped start; no streamed shake
    targets), so neither its start nor its 70 ms depend on the driver being scheduled. A board
    without the script gets the impulse streamed, an error that names the file to upload, and a
    warning on /diagnostics."""

    from s2l_drivers.maestro import RESTART_SCRIPT_WITH_PARAMETER
    from s2l_drivers.maestro_script import load_script

    board = MaestroEmulator(str(tmp_path / "ttyACM0"), script=load_script() if stored else None)
    try:
        proc, pub, bus = _driver_on(ros, board)
        # stamped 1 s ahead (the sequencer: 50 ms), so that even a slow first delivery arrives before it
        pub.publish(_shake_primitive((ros.node.get_clock().now() + rclpy_duration(1.0)).to_msg()))
        done = "board_impulses" if stored else "board_impulse_failures"
        assert ros.spin_until(lambda: bus()[done] == "1", timeout=20), ros.stop(proc)
        ros.spin_for(1.5)   # the stamp and the trajectory's 0.2 s have passed
        starts = [c for c in board.received if c[0] == RESTART_SCRIPT_WITH_PARAMETER]
        streamed = [c[2] | c[3] << 7 for c in board.received if c[0] == SET_TARGET and c[1] == 0]
        assert len(starts) == 1 and starts[0][1] == 0, starts
        wait_ms = starts[0][2] | starts[0][3] << 7
        assert 0 < wait_ms <= 1000, wait_ms               # sent as it arrived, ahead of its stamp
        if stored:
            assert 6622 not in streamed, streamed          # the board played it
            assert board.channels[0].target == 6000        # and left the servo at neutral
        else:
            assert 6622 in streamed and streamed[-1] == 6000, streamed
        output = ros.stop(proc)
        assert proc.returncode == 0, output
        if not stored:
            assert "did not run its script's shake_impulse" in output and "maestro_script.txt" in output, output
    finally:
        board.unplug()

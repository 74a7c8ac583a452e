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


@pytest.mark.parametrize("port", ["''", "' '"])
def test_empty_port_refuses_to_start_naming_it(ros, port):
    """`-p port:=''` used to start a driver retrying "cannot open ''" for ever."""
    proc = ros.launch("s2l_drivers", "servo_driver", port=port)
    try:
        proc.wait(timeout=30)
    finally:
        out = ros.stop(proc)
    assert proc.returncode == 2, out
    assert "parameter 'port'" in out and "/dev/ttyACM0" in out and "Traceback" not in out, out


def test_a_trajectory_that_arrives_after_its_start_is_reported(ros, tmp_path):
    """A trajectory stamped ahead (as the sequencer stamps them) that arrives after its start has
    its first part skipped: servo_driver says so in its log and counts it on /diagnostics, where
    it also reports the longest gap between its control updates while one played."""
    from builtin_interfaces.msg import Duration
    from diagnostic_msgs.msg import DiagnosticArray
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    board = MaestroEmulator(str(tmp_path / "ttyACM0"))
    try:
        diags = ros.collect(DiagnosticArray, "/diagnostics")
        proc = ros.launch("s2l_drivers", "servo_driver", port=board.path)
        pub = ros.publisher(JointTrajectory, "/s2l/servo/command")
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout=30), ros.stop(proc)

        def bus():
            return node_diagnostics(diags, "/s2l/servo_driver")
        assert ros.spin_until(lambda: bus() is not None and bus()["late_trajectories"] == "0", timeout=20)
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


def rclpy_duration(seconds: float):
    from rclpy.duration import Duration

    return Duration(nanoseconds=int(seconds * 1e9))

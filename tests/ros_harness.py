"""Test harness for real nodes on real executors over real DDS (private ROS_DOMAIN_ID).

    def test_x(ros):                      # fixture from tests/conftest.py
        sub = ros.collect(JointState, "/s2l/servo/state")
        proc = ros.launch("s2l_drivers", "servo_driver", port=path)
        assert ros.spin_until(lambda: len(sub) > 10, timeout=20)

Executables are started the way `ros2 run` finds them (get_package_prefix/lib/<pkg>/<exe>) and
are stopped with SIGINT (clean shutdown), then SIGKILL if they hang.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
from collections.abc import Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor

# Executables that moved package with the one-way layers (issue 11): s2l-sim is installed by
# s2l_tasks since its `calibrate` needs the rig and the readout. Callers still naming the old
# package are sent to the new one; delete an entry when no test names the old package any more.
MOVED_EXECUTABLES = {("s2l_drivers", "s2l-sim"): "s2l_tasks"}


def executable_path(pkg: str, exe: str) -> str:
    from ament_index_python.packages import get_package_prefix

    pkg = MOVED_EXECUTABLES.get((pkg, exe), pkg)
    return os.path.join(get_package_prefix(pkg), "lib", pkg, exe)


def _param_arg(name, value) -> str:
    if isinstance(value, bool):
        value = "true" if value else "false"
    elif isinstance(value, (list, tuple)):
        value = "[" + ",".join(repr(v) if isinstance(v, str) else str(v) for v in value) + "]"
    return f"{name}:={value}"


class RosHarness:
    def __init__(self, name: str = "s2l_test"):
        from s2l_common.dds import use_project_profile

        # as every node does (node_main): images fit the participant's shared memory; the
        # executables launched below inherit it
        use_project_profile()
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.procs: list[subprocess.Popen] = []

    def collect(self, msg_type, topic: str, qos=None) -> list:
        from s2l_common.topics import qos_profile

        got: list = []
        self.node.create_subscription(msg_type, topic, got.append, qos or qos_profile(topic))
        return got

    def publisher(self, msg_type, topic: str, qos=None):
        from s2l_common.topics import qos_profile

        return self.node.create_publisher(msg_type, topic, qos or qos_profile(topic))

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
            for p in self.procs:
                if p.poll() not in (None, 0):
                    raise AssertionError(f"{p.args[0]} exited with {p.returncode}")
        return predicate()

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def launch(self, pkg: str, exe: str, *args: str, **params) -> subprocess.Popen:
        cmd = [executable_path(pkg, exe), *args]
        if params:
            cmd += ["--ros-args"] + [x for k, v in params.items() for x in ("-p", _param_arg(k, v))]
        proc = subprocess.Popen(cmd, env=os.environ.copy(), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        self.procs.append(proc)
        return proc

    @staticmethod
    def stop(proc: subprocess.Popen, timeout: float = 10.0) -> str:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        return proc.stdout.read() if proc.stdout else ""

    def close(self) -> None:
        for p in self.procs:
            self.stop(p)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def free_port() -> int:
    """A TCP port free on this machine now (for a test's s2l_viz: runs in parallel must not share one)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def node_diagnostics(arrays: list, node: str) -> dict | None:
    """The key/values of the newest DiagnosticStatus whose "node" value is ``node`` (a node's fully
    qualified name) among collected DiagnosticArrays; None before it has reported."""
    for array in reversed(arrays):
        for status in array.status:
            values = {kv.key: kv.value for kv in status.values}
            if values.get("node") == node:
                return values
    return None

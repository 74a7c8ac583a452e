"""Two separate processes exchange SensorBlocks over real DDS (Fast DDS), private domain."""
from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="run with `make test`")
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from s2l_msgs.msg import SensorBlock  # noqa: E402

pytestmark = pytest.mark.ros
HERE = pathlib.Path(__file__).parent


def test_sensor_blocks_cross_process():
    count = 25
    topic = "/s2l/bending/raw"
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("s2l_test_block_subscriber", context=context)
        got: list[SensorBlock] = []
        node.create_subscription(SensorBlock, topic, got.append,
                                 QoSProfile(depth=count, reliability=ReliabilityPolicy.RELIABLE))
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        child = subprocess.Popen([sys.executable, str(HERE / "sensor_block_publisher.py"), topic, str(count)],
                                 env=os.environ.copy(), stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60.0
        while len(got) < count and time.monotonic() < deadline and child.poll() in (None, 0):
            executor.spin_once(timeout_sec=0.1)
        _, err = child.communicate(timeout=30)
        assert child.returncode == 0, f"publisher failed ({child.returncode}): {err}"
        assert len(got) == count, f"received {len(got)} of {count} blocks"
        indices = [m.first_sample_index for m in got]
        assert indices == [20 * k for k in range(count)], "blocks lost or reordered"
        last = np.asarray(got[-1].data, dtype=np.float32).reshape(20, 12)
        assert last[3, 5] == pytest.approx(20 * (count - 1) + 3 + 0.05, abs=1e-4)
        assert got[0].channel_names[11] == "gauge_11"
    finally:
        rclpy.shutdown(context=context)

"""daq_driver's block assembly, overflow gap and missing-driver message, at the nidaqmx boundary."""
from __future__ import annotations

import numpy as np
import pytest

from fake_nidaqmx import FakeTask, fake_module
from s2l_drivers.daq import DaqAcquisition, DaqConfig, DaqUnavailable


@pytest.fixture(autouse=True)
def _reset():
    FakeTask.instances.clear()


def test_blocks_are_sample_major_and_continuous():
    clock = iter(np.arange(0, 100, 0.02))
    acq = DaqAcquisition(DaqConfig(), fake_module(), now=lambda: next(clock))
    blocks = [acq.next_block() for _ in range(5)]
    task = FakeTask.instances[0]
    assert task.channels == "cDAQ1Mod1/ai0:11" and task.rate == 1000.0 and task.buffer == 2000
    assert [b.first_sample_index for b in blocks] == [0, 20, 40, 60, 80]
    assert all(b.data.shape == (20, 12) and b.data.dtype == np.float32 for b in blocks)
    # sample s, channel c == s*0.001 + c: the (C, N) nidaqmx layout was transposed correctly
    np.testing.assert_allclose(blocks[2].data[3, 7], 43 * 0.001 + 7, rtol=1e-6)
    # stamps advance by exactly block/rate after the first anchor
    assert blocks[3].t0 - blocks[2].t0 == pytest.approx(0.020)
    assert all(b.gap == 0 for b in blocks)


def test_overflow_restarts_the_task_and_shows_a_gap():
    t = {"now": 0.0}

    def configure(task, k):
        if k == 0:
            task.overflow_on_read = {3}

    def now():
        t["now"] += 0.02
        return t["now"]

    logs = []
    acq = DaqAcquisition(DaqConfig(), fake_module(configure), now=now, log=logs.append)
    blocks = [acq.next_block() for _ in range(4)]
    assert len(FakeTask.instances) == 2 and FakeTask.instances[0].closed, "task restarted"
    assert acq.restarts == 1 and "-200279" in logs[0]
    idx = [b.first_sample_index for b in blocks]
    assert idx[:2] == [0, 20]
    assert blocks[2].gap > 0 and idx[2] == 40 + blocks[2].gap, "lost samples show as an index jump"
    assert idx[3] == idx[2] + 20
    assert acq.samples_lost == blocks[2].gap


def test_saturated_channels_are_reported():
    def configure(task, k):
        task.value_fn = lambda s, c: 10.0 if c == 4 else 0.1
    acq = DaqAcquisition(DaqConfig(), fake_module(configure), now=lambda: 0.0)
    assert acq.next_block().saturated == ["ai4"]


def test_missing_ni_daqmx_driver_points_to_the_simulated_rig():
    acq = DaqAcquisition(DaqConfig())   # the real nidaqmx package, no NI driver on this machine
    with pytest.raises(DaqUnavailable, match="NI-DAQmx is not installed.*rig_sim"):
        acq.open()


@pytest.mark.ros
def test_daq_driver_executable_refuses_to_start_without_the_driver(ros):
    proc = ros.launch("s2l_drivers", "daq_driver")
    proc.wait(timeout=60)
    out = proc.stdout.read()
    assert proc.returncode == 2, out
    assert "NI-DAQmx is not installed" in out and "rig_sim" in out


@pytest.mark.ros
def test_daq_driver_node_publishes_blocks_over_dds(ros):
    """The real node class on a real executor, with only nidaqmx.Task faked."""
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from s2l_common.blocks import unpack
    from s2l_drivers.daq_driver_node import DaqDriver
    from s2l_msgs.msg import SensorBlock

    got = ros.collect(SensorBlock, "/s2l/bending/raw")
    context = rclpy.Context()
    rclpy.init(context=context)
    # in-process, the node gets no default namespace from node_main: give it the graph's
    node = DaqDriver(nidaqmx_module=fake_module(), context=context, namespace="/s2l")
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        assert ros.spin_until(lambda: len(got) >= 10, timeout=30)
        idx = [m.first_sample_index for m in got[:10]]
        assert all(b - a == 20 for a, b in zip(idx, idx[1:])), idx
        x = unpack(got[5])
        assert x.shape == (20, 12) and got[5].unit == "V" and got[5].channel_names[0] == "ai0"
        assert got[5].header.frame_id == "arm_base"   # a frame (the topic table's), not the device
    finally:
        node.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)

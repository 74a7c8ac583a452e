"""rig_sim's fault injection as its own process over real DDS (the rig_sim/fault/... services and
their fault_* parameters; the fault logic itself: tests/drivers/test_rig_faults.py)."""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.ros

NS = 1_000_000_000


def ns(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


def _call(ros, srv_type, name, request=None, timeout=20):
    client = ros.node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=timeout), f"{name} not available"
    fut = client.call_async(request or srv_type.Request())
    assert ros.spin_until(fut.done, timeout=timeout), f"{name}: no answer"
    return fut.result()


def _set_params(ros, node_name, **values):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(ros.node, node_name)
    assert client.wait_for_services(timeout_sec=20)
    fut = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    assert ros.spin_until(fut.done, timeout=20)
    return fut.result().results


def _fields(message: str) -> dict:
    """The key=value fields of a fault service's answer (rig_faults.Fault.describe)."""
    return {k: int(v) if v.isdigit() else v for k, v in (kv.split("=") for kv in message.split("; ")[-1].split())}


@pytest.mark.flaky(reruns=2)  # DDS discovery of the services on 2 shared cores
def test_fault_injection_gap_nan_burst_and_maestro_unplug(ros, tmp_path):
    """The three rig_sim/fault/... services over DDS: a gap of exactly fault_gap_samples in
    first_sample_index from the answer's first_sample on; NaN on exactly the answer's samples and
    fault_nan_channels; the Maestro unplugged for fault_unplug_s of sim time (servo_driver's
    servo/state stops, then resumes by itself after the replug). Bad values are refused, naming
    the parameter and what is allowed."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from s2l_common.blocks import unpack
    from s2l_msgs.msg import SensorBlock

    port = str(tmp_path / "maestro")
    blocks = ros.collect(SensorBlock, "/s2l/bending/raw")
    states = ros.collect(JointState, "/s2l/servo/state")
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    sim = ros.launch("s2l_drivers", "rig_sim", rate_factor=2.0, render="off", maestro_port=port)
    driver = ros.launch("s2l_drivers", "servo_driver", port=port, use_sim_time=True)
    assert ros.spin_until(lambda: len(blocks) > 20 and len(states) > 10, timeout=60), ros.stop(sim) + ros.stop(driver)

    results = _set_params(ros, "/s2l/rig_sim", fault_gap_samples=45, fault_nan_samples=30,
                          fault_nan_channels="gauge_m2_b,gauge_m4_c", fault_unplug_s=3.0)
    assert all(r.successful for r in results), results
    refused = _set_params(ros, "/s2l/rig_sim", fault_nan_channels="gauge_m9_z")
    assert not refused[0].successful and "gauge_m9_z not a channel" in refused[0].reason
    refused = _set_params(ros, "/s2l/rig_sim", fault_gap_samples=0)
    assert not refused[0].successful and "fault_gap_samples" in refused[0].reason

    gap = _call(ros, Trigger, "/s2l/rig_sim/fault/drop_samples")
    assert gap.success, gap.message
    g = _fields(gap.message)
    assert g["kind"] == "drop_samples" and g["end_sample"] - g["first_sample"] == 45 and g["first_sample"] % 20 == 0
    assert ros.spin_until(lambda: blocks[-1].first_sample_index > g["end_sample"], timeout=30)
    nan = _call(ros, Trigger, "/s2l/rig_sim/fault/nan_burst")
    assert nan.success, nan.message
    n = _fields(nan.message)
    assert n["end_sample"] - n["first_sample"] == 30
    assert ros.spin_until(lambda: blocks[-1].first_sample_index > max(g["end_sample"], n["end_sample"]) + 40,
                          timeout=30)

    idx = [(b.first_sample_index, b.num_samples) for b in blocks]
    missing = [k for (f, c), (f2, _) in zip(idx, idx[1:]) for k in range(f + c, f2)]
    assert missing == list(range(g["first_sample"], g["end_sample"])), missing[:5]
    bad = {}
    for b in blocks:
        data = unpack(b)
        for row, col in zip(*np.nonzero(np.isnan(data))):
            bad.setdefault(b.first_sample_index + int(row), set()).add(b.channel_names[col])
    assert sorted(bad) == list(range(n["first_sample"], n["end_sample"]))
    assert all(chans == {"gauge_m2_b", "gauge_m4_c"} for chans in bad.values())
    t0 = blocks[0].header.stamp.sec * NS + blocks[0].header.stamp.nanosec - blocks[0].first_sample_index * 1_000_000
    assert g["start_ns"] == t0 + g["first_sample"] * 1_000_000

    unplug = _call(ros, Trigger, "/s2l/rig_sim/fault/unplug_maestro")
    assert unplug.success, unplug.message
    u = _fields(unplug.message)
    # 3 s of sim time at rate_factor 2: longer than the 1 Hz diagnostics period, so a report
    # falls inside it (1.5 s, 0.75 s of wall time, was missed by about one run in four)
    assert u["end_sample"] - u["first_sample"] == 3000
    again = _call(ros, Trigger, "/s2l/rig_sim/fault/unplug_maestro")
    assert not again.success and "already unplugged" in again.message
    n_states = len(states)
    # servo/state stops while the board is gone and comes back by itself after the replug
    assert ros.spin_until(lambda: len(states) > n_states and ns(states[-1].header.stamp) > u["end_ns"] + 200_000_000,
                          timeout=40), ros.stop(driver)
    stamps = np.array([ns(s.header.stamp) for s in states], np.int64)
    during = stamps[(stamps > u["start_ns"] + 300_000_000) & (stamps < u["end_ns"])]
    assert during.size == 0, (during - u["start_ns"]) / 1e9

    def sim_values():
        return [{kv.key: kv.value for kv in s.values} for d in diags for s in d.status
                if s.name == "rig_sim: simulation"]
    assert ros.spin_until(lambda: sim_values()[-1]["maestro_plugged"] == "True", timeout=10)
    values = sim_values()
    assert any(v["maestro_plugged"] == "False" for v in values), values
    assert values[-1]["fault_samples_dropped"] == "45" and values[-1]["fault_unplugs"] == "1"
    for proc in (driver, sim):
        out = ros.stop(proc)
        assert proc.returncode == 0, out


def test_bad_fault_channels_refuse_to_start_naming_them(ros, tmp_path):
    proc = ros.launch("s2l_drivers", "rig_sim", maestro_port=str(tmp_path / "maestro"), render="off",
                      fault_nan_channels="gauge_m1_a,bogus")
    proc.wait(timeout=60)
    out = proc.stdout.read()
    assert proc.returncode == 2, out
    assert "fault_nan_channels" in out and "bogus not a channel" in out and "gauge_m1_a" in out, out

"""rig_sim as its own process (the `ros2 run` executable) over real DDS: continuous gauge blocks
and the right rates on the sim clock, and the real servo_driver driving the simulated arm through
the simulated Maestro's pseudo-terminal (grasp, bend, regrasp)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from s2l_drivers.sim.sensors import rendering_available

pytestmark = pytest.mark.ros

NS = 1_000_000_000


def ns(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


@pytest.mark.flaky(reruns=2)  # rates over DDS on 2 shared cores
def test_publishes_10_s_with_continuous_indices_and_rates(ros, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Image

    from s2l_common.blocks import unpack
    from s2l_msgs.msg import MarkerFrame, SensorBlock, SimTruth

    render_ok, why = rendering_available()
    blocks = ros.collect(SensorBlock, "/s2l/bending/raw")
    truth = ros.collect(SimTruth, "/s2l/sim/truth")
    markers = ros.collect(MarkerFrame, "/s2l/camera/markers")
    images = ros.collect(Image, "/s2l/camera/image_raw")
    clock = ros.collect(Clock, "/clock")
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    proc = ros.launch("s2l_drivers", "rig_sim", rate_factor=3.0, bypass_tracker=True,
                      render="auto", maestro_port=str(tmp_path / "maestro"))
    span_ns = 10 * NS

    def covered() -> bool:
        return len(blocks) > 1 and ns(blocks[-1].header.stamp) - ns(blocks[0].header.stamp) >= span_ns + 200_000_000

    assert ros.spin_until(covered, timeout=60), ros.stop(proc)
    assert ros.spin_until(lambda: any(s.name == "rig_sim: simulation" for d in diags for s in d.status), timeout=10)
    output = ros.stop(proc)
    assert proc.returncode == 0, output

    # gauge blocks: continuous first_sample_index, stamp = first sample on one 1 kHz sim clock
    idx = np.array([b.first_sample_index for b in blocks], np.int64)
    assert np.all(np.diff(idx) == 20), np.unique(np.diff(idx))
    t0 = ns(blocks[0].header.stamp)
    stamps = np.array([ns(b.header.stamp) for b in blocks], np.int64)
    np.testing.assert_array_equal(stamps - t0, (idx - idx[0]) * 1_000_000)
    b = blocks[-1]
    assert b.unit == "V" and b.header.frame_id == "arm_base" and b.sample_rate_hz == 1000.0
    assert b.channel_names == [f"gauge_m{m}_{c}" for m in range(1, 5) for c in "abc"]
    assert unpack(b).shape == (20, 12) and np.all(np.isfinite(unpack(b)))

    def in_window(msgs):
        return [m for m in msgs if t0 <= ns(m.header.stamp) < t0 + span_ns]

    # rates relative to sim time, in the 10 s window
    assert len(in_window(blocks)) == 500
    assert 99 <= len(in_window(truth)) <= 101   # 10 Hz over 10 s; the window edges may cut one
    frames = in_window(markers)                     # reliable: none lost
    assert len(frames) in (300, 301)
    fi = np.array([m.frame_index for m in frames])
    assert np.all(np.diff(fi) == 1)
    assert len(frames[0].marker_ids) == 19 and len(frames[0].xy) == 38
    status = [s for d in diags for s in d.status if s.name == "rig_sim: simulation"][-1]
    values = {kv.key: kv.value for kv in status.values}
    if render_ok:
        # one image per camera frame is published (30 per sim second); best effort at 3x real
        # time to a busy Python subscriber loses some, and every one that arrives is on the grid
        sim_s = float(values["sim_time_s"])
        assert abs(int(values["images_published"]) - 30 * sim_s) <= 2, values
        assert abs(int(values["images_published"]) - int(values["markers_published"])) <= 1, values
        got = in_window(images)
        assert 30 <= len(got) <= 301, len(got)
        img = got[-1]
        assert (img.width, img.height, img.encoding, img.step) == (640, 480, "bgr8", 640 * 3)
        assert {ns(i.header.stamp) for i in got} <= {ns(m.header.stamp) for m in markers}
    # /clock runs ahead of (or with) the data it publishes and never goes back
    ct = np.array([ns(c.clock) for c in clock], np.int64)
    assert len(ct) > 100 and np.all(np.diff(ct) > 0) and ct[-1] >= stamps[-1]
    assert 0 <= ns(truth[-1].header.stamp) - t0 and truth[-1].container == "bar" and truth[-1].label == "+4"
    assert float(values["real_time_factor"]) > 0.5 and "rendering" in values
    if not render_ok:
        assert "unavailable" in values["rendering"], values
        pytest.skip(f"rates checked except images: rendering unavailable ({why})")


def _traj(**angles):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    t = JointTrajectory(joint_names=list(angles))
    t.points = [JointTrajectoryPoint(positions=[float(v) for v in angles.values()],
                                     time_from_start=Duration(sec=0, nanosec=50_000_000))]
    return t


def test_servo_driver_drives_the_simulated_arm_grasp_bend_regrasp(ros, tmp_path):
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from s2l_common.blocks import unpack
    from s2l_drivers.sim.stepper import side_servo_table
    from s2l_msgs.msg import SensorBlock, SimTruth

    two_cells = side_servo_table(cells=[2])[2]
    assert two_cells["servo"] == "bend_right" and two_cells["angle"] is not None

    port = str(tmp_path / "maestro")
    truth = ros.collect(SimTruth, "/s2l/sim/truth")
    blocks = ros.collect(SensorBlock, "/s2l/bending/raw")
    states = ros.collect(JointState, "/s2l/servo/state")
    sim = ros.launch("s2l_drivers", "rig_sim", rate_factor=3.0, render="off", noise=False,
                     container="bar", payload_mass_g=60.0, payload_position="+4", maestro_port=port)
    assert ros.spin_until(lambda: len(truth) > 0, timeout=60), ros.stop(sim)
    driver = ros.launch("s2l_drivers", "servo_driver", port=port, use_sim_time=True)
    assert ros.spin_until(lambda: len(states) > 5 and not math.isnan(states[-1].position[0]), timeout=30), \
        ros.stop(driver)
    pub = ros.publisher(JointTrajectory, "/s2l/servo/command")
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout=20)
    assert not truth[-1].label == "" and truth[-1].grasp_cell == 0.0

    def settle(pred, what, timeout=40):
        assert ros.spin_until(lambda: pred(truth[-1]), timeout=timeout), \
            f"{what}: last truth {truth[-1]}\n{ros.stop(driver)}\n{ros.stop(sim)}"

    # grasp at the bar's centre: o = +4, the bar tilts ~43 deg toward its heavy (+x) end
    pub.publish(_traj(gripper=1.2))
    settle(lambda t: t.label == "+4" and abs(t.tilt_deg - 43.15) < 3.0, "first grasp")
    # the shake servo follows the commanded impulse: the gauges ring. Compared on 20 ms block
    # means (the 3-9 Hz bending modes), after 5 s of sim time for the grasp transient to decay
    n_grasped = len(blocks)
    assert ros.spin_until(lambda: len(blocks) >= n_grasped + 250, timeout=30)
    swing = lambda bs: np.diff([unpack(b).mean(axis=0) for b in bs], axis=0).std(axis=0).max()  # noqa: E731
    quiet = swing(blocks[-25:])
    n_before = len(blocks)
    pub.publish(_traj(shake=math.radians(14)))
    ros.spin_for(0.03)
    pub.publish(_traj(shake=0.0))
    assert ros.spin_until(lambda: len(blocks) >= n_before + 50, timeout=20)
    rung = swing(blocks[n_before:n_before + 50])
    assert rung > 3 * quiet, (rung, quiet)
    # set down, bend the arm two cells toward +x, close, straighten: regrasped at cell +2
    pub.publish(_traj(gripper=0.0))
    settle(lambda t: abs(t.tilt_deg) < 2.0, "set down")
    pub.publish(_traj(bend_right=two_cells["angle"]))
    ros.spin_for(1.0)   # ~3 s of sim time for the arm to swing over and settle
    pub.publish(_traj(gripper=1.2))
    settle(lambda t: t.grasp_cell == 2.0, "regrasp")
    pub.publish(_traj(bend_right=0.0))
    settle(lambda t: t.label == "+2" and abs(t.tilt_deg - 21.51) < 3.0, "after the regrasp")
    for proc in (driver, sim):
        out = ros.stop(proc)
        assert proc.returncode == 0, out


def test_the_board_times_the_shake_impulse_to_the_sample_at_3x_real_time(ros, tmp_path):
    """The sequencer's shake trajectory through servo_driver starts the simulated board's script;
    the rig plays its impulse as a batch trial's (RigSim.start_impulse: the grasp's servo latency,
    outward-phase scatter and gain), on sim time to the sample. At 3x real time every host delay
    is three times longer in sim time, and still the shake stays out exactly the draw's length."""
    from diagnostic_msgs.msg import DiagnosticArray
    from trajectory_msgs.msg import JointTrajectory

    from s2l_drivers.sim.cli import load_params
    from s2l_drivers.sim.stepper import RigSim
    from s2l_msgs.msg import SimTruth
    from test_servo_driver_node import _shake_primitive

    seed = 3
    ref = RigSim(load_params("bending", None), "bar", seed=seed)   # the same rig draw, without ROS
    ref.set_object(60.0, "+4")
    ref.set_targets(gripper=ref.gripper_closed)
    ref.step(700)
    assert ref.holding
    expect_ms = round(ref.draws.out_s / ref.dt) * ref.dt * 1e3

    port = str(tmp_path / "maestro")
    truth = ros.collect(SimTruth, "/s2l/sim/truth")
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    sim = ros.launch("s2l_drivers", "rig_sim", rate_factor=3.0, render="off", seed=seed, container="bar",
                     payload_mass_g=60.0, payload_position="+4", maestro_port=port)
    assert ros.spin_until(lambda: len(truth) > 0, timeout=60), ros.stop(sim)
    driver = ros.launch("s2l_drivers", "servo_driver", port=port, use_sim_time=True)
    pub = ros.publisher(JointTrajectory, "/s2l/servo/command")
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout=30), ros.stop(driver)
    pub.publish(_traj(gripper=1.2))
    assert ros.spin_until(lambda: truth[-1].tilt_deg > 30.0, timeout=30), ros.stop(sim)   # grasped: +4 tilts

    def rig():
        return next(({kv.key: kv.value for kv in st.values} for d in reversed(diags) for st in d.status
                     if st.name == "rig_sim: simulation"), {})
    stamp = truth[-1].header.stamp
    stamp.sec += 1   # 1 s of sim time ahead, as the sequencer stamps its motions ahead
    pub.publish(_shake_primitive(stamp))
    assert ros.spin_until(lambda: rig().get("board_impulses") == "1" and rig().get("last_shake_out_ms") != "nan",
                          timeout=60), f"{rig()}\n{ros.stop(driver)}\n{ros.stop(sim)}"
    assert float(rig()["last_shake_out_ms"]) == pytest.approx(expect_ms, abs=0.5), (rig(), expect_ms)
    assert 55.0 <= expect_ms <= 85.0   # 70 ms and the rig's scatter (4 ms std)
    for proc in (driver, sim):
        out = ros.stop(proc)
        assert proc.returncode == 0, out


@pytest.mark.parametrize("params, named", [
    ({"payload_position": "+7"}, "payload_position"),
    ({"container": "box"}, "container"),
    ({"rate_factor": -1.0}, "rate_factor"),
])
def test_invalid_parameters_refuse_to_start_naming_them(ros, tmp_path, params, named):
    proc = ros.launch("s2l_drivers", "rig_sim", maestro_port=str(tmp_path / "maestro"), **params)
    proc.wait(timeout=60)
    out = proc.stdout.read()
    assert proc.returncode == 2, out
    assert named in out and "allowed" in out, out


@pytest.mark.parametrize("taken", ["file", "folder"])
def test_maestro_port_on_a_path_taken_refuses_to_start_and_keeps_it(ros, tmp_path, taken):
    port = tmp_path / "maestro"
    if taken == "file":
        port.write_bytes(b"the user's data")
    else:
        port.mkdir()
        (port / "inside").write_text("kept")
    proc = ros.launch("s2l_drivers", "rig_sim", maestro_port=str(port))
    try:
        proc.wait(timeout=60)
    finally:
        out = ros.stop(proc)
    assert proc.returncode == 2, out
    assert "parameter 'maestro_port'" in out and str(port) in out and "Traceback" not in out, out
    if taken == "file":
        assert port.read_bytes() == b"the user's data"
    else:
        assert (port / "inside").read_text() == "kept"

"""Reproducibility, sensors, bags, the CLI, bad parameters and the step-wise API."""

from __future__ import annotations

import math

import numpy as np
import pytest

from s2l_common import bags
from s2l_common.contract import stamp_to_ns
from s2l_drivers.sim import cli
from s2l_drivers.sim.batch import BatchSimulator
from s2l_drivers.sim.dataset import dataset_specs, generate_bag
from s2l_drivers.sim.model import RigModel
from s2l_drivers.sim.params import SimParamError, SimParams, TrialSpec
from s2l_drivers.sim.sensors import GaugeModel, rendering_available
from s2l_drivers.sim.stepper import RigSim


@pytest.fixture(scope="module")
def bend():
    return SimParams.default("bending")


# ------------------------------------------------------------------------------ reproducibility
def test_same_seed_bit_identical_across_runs_threads_and_chunks(bend):
    specs = [TrialSpec.make("cross", m, lab) for m in (20, 100) for lab in ("coor1", "coor4")]
    with BatchSimulator(bend, "cross", nthread=2) as a:
        ra = a.simulate(specs, seed=42, chunk=4)
    with BatchSimulator(bend, "cross", nthread=1) as b:
        b.simulate(specs[::-1], seed=7)  # other trials first: must not matter
        rb = b.simulate(specs[:2], seed=42, chunk=1) + b.simulate(specs[2:], seed=42, first_index=2)
        rc = b.simulate(specs[:1], seed=43)
    for x, y in zip(ra, rb):
        assert x.gauges.tobytes() == y.gauges.tobytes()
        assert x.markers_xy.tobytes() == y.markers_xy.tobytes()
        assert x.servo.tobytes() == y.servo.tobytes()
    assert ra[0].gauges.tobytes() != rc[0].gauges.tobytes()


def test_reshake_continues_the_grasp_with_fresh_impulses(bend):
    """iter_reshake: shake 0 is the trial of iter_simulate; later shakes keep the grasp's draws,
    draw the impulse again, and continue the one simulation (no jump between shakes)."""
    specs = [TrialSpec.make("bar", 60, lab) for lab in ("-3", "+3")]
    with BatchSimulator(bend, "bar", nthread=2) as sim:
        single = sim.simulate(specs, seed=11)
        grasps = list(sim.iter_reshake(specs, seed=11, shakes=3, chunk=1))
        again = list(sim.iter_reshake(specs[1:], seed=11, shakes=2, first_index=1))
    for one, shakes in zip(single, grasps):
        assert len(shakes) == 3
        assert shakes[0].gauges.tobytes() == one.gauges.tobytes()
        assert shakes[0].markers_xy.tobytes() == one.markers_xy.tobytes()
        first = shakes[0].draws
        for prev, tr in zip(shakes, shakes[1:]):
            d = tr.draws
            assert d.yaw_rad == first.yaw_rad and d.grasp_offset == first.grasp_offset
            assert np.array_equal(d.gauge_offset, first.gauge_offset)
            assert d.impulse_gain != first.impulse_gain and d.noise_seed != first.noise_seed
            # continuous: this shake's first sample follows the previous shake's last one
            assert abs(float(tr.tilt_deg[0]) - float(prev.tilt_deg[-1])) < 0.05
            assert np.abs(tr.gauges[0] - prev.gauges[-1]).max() < 0.05
            assert tr.start_sample == prev.start_sample + prev.nstep
            assert np.ptp(tr.servo[tr.shake_start_step:tr.shake_end_step, 0]) > 0.1   # it shook
        assert not np.array_equal(shakes[1].window_gauges(), shakes[2].window_gauges())
    # reproducible whatever the chunking and the grasps simulated with it
    assert again[0][1].gauges.tobytes() == grasps[1][1].gauges.tobytes()
    with pytest.raises(SimParamError, match="shakes must be >= 1"):
        next(BatchSimulator(bend, "bar", nthread=1).iter_reshake(specs, seed=1, shakes=0))


def test_stepper_reshake_draws_the_impulse_again(bend):
    sim = RigSim(bend, "bar", seed=5)
    sim.set_object(60.0, "+2")
    sim.set_targets(gripper=sim.gripper_closed)
    sim.step(400)
    assert sim.holding
    first = sim.draws
    sim.start_impulse()
    assert sim.draws is first
    sim.step(400)
    sim.start_impulse()
    assert sim.draws.impulse_gain != first.impulse_gain
    assert sim.draws.yaw_rad == first.yaw_rad and np.array_equal(sim.draws.gauge_offset, first.gauge_offset)
    sim.set_targets(gripper=0.0)
    sim.step(400)
    assert not sim.holding
    sim.set_targets(gripper=sim.gripper_closed)
    sim.step(400)
    assert sim.holding
    regrasped = sim.draws
    assert regrasped.yaw_rad != first.yaw_rad   # a new grasp draws everything again
    sim.start_impulse()
    assert sim.draws is regrasped
    # driven like rig_sim: the shake servo's command leaving its rest is a shake
    sim.step(400)
    sim.set_targets(shake=0.24)
    sim.set_targets(shake=0.24)   # the same command again: the same shake
    third = sim.draws
    assert third.impulse_gain != regrasped.impulse_gain and third.yaw_rad == regrasped.yaw_rad
    sim.set_targets(shake=0.0)
    assert sim.draws is third
    sim.close()


def test_gauge_model_range_and_quantisation(bend):
    g = GaugeModel(bend)
    v = g.quantise(np.array([-50.0, -10.0, 0.0, 1.23456, 10.0, 50.0]))
    assert v[0] == -10.0 and v[-1] == pytest.approx(10.0, abs=1e-6)
    lsb = 20.0 / 65535
    codes = (v.astype(np.float64) + 10.0) / lsb
    np.testing.assert_allclose(codes, np.round(codes), atol=2e-3)  # on the 16-bit grid (float32)


def test_markers_and_gauges_shapes_and_order(bend):
    cam = SimParams.default("camera")
    with BatchSimulator(cam, "cross", nthread=1) as sim:
        (t,) = sim.simulate([TrialSpec.make("cross", 40, "coor2")], seed=1)
    assert t.gauges.shape == (t.nstep, 9) and t.gauges.dtype == np.float32
    w = t.window_markers()
    assert w.shape == (90, 38)  # 3 s at 30 Hz, 19 markers x (x, y)
    assert t.markers_visible.all()
    # ids are ordered top to bottom: mean image y increases with the id. The markers sit in pairs
    # at equal heights; the arm bent by the payload (and its creep) tilts a pair by a few px, so
    # pair to pair y grows by ~20 px while within a pair it may fall a little
    y = np.nanmean(t.markers_xy[:, 1::2], axis=0)
    pairs = y[:18].reshape(9, 2)
    assert np.all(np.abs(np.diff(pairs, axis=1)) < 6.0), pairs
    assert np.all(np.diff(pairs.mean(axis=1)) > 10.0) and y[18] > pairs[-1].max(), y
    assert 0 < np.nanmin(t.markers_xy[:, 0::2]) and np.nanmax(t.markers_xy[:, 0::2]) < 640
    assert t.window_gauges().shape == (3000, 9)


# ------------------------------------------------------------------------------ bags
@pytest.fixture(scope="module")
def small_bag(tmp_path_factory, bend):
    out = tmp_path_factory.mktemp("bags") / "cross_bend"
    specs = dataset_specs(bend, "cross", [100, 20], ["coor1", "coor3"], 1)
    res = generate_bag(out, bend, specs, seed=3)
    return out, specs, res


def test_bag_reads_back_with_anyreader(small_bag, bend):
    from rosbags.highlevel import AnyReader

    out, specs, res = small_bag
    assert (out / "metadata.yaml").exists() and len(list(out.glob("*.mcap"))) == 1
    nstep = bend.timing.nstep
    with AnyReader([out]) as r:  # types only from the definitions embedded in the bag
        topics = {c.topic: c.msgtype for c in r.connections}
        generated = ("/s2l/bending/raw", "/s2l/camera/markers", "/s2l/servo/state",
                     "/s2l/trial/events", "/s2l/sim/truth")   # what the rig's sensors + sequencer record
        assert topics == {k: bags.S2L_TOPICS[k] for k in generated}
        blocks, events, frames, joints = [], [], [], []
        for c, _t, raw in r.messages():
            msg = r.deserialize(raw, c.msgtype)
            if c.topic == "/s2l/bending/raw":
                blocks.append(msg)
            elif c.topic == "/s2l/trial/events":
                events.append(msg)
            elif c.topic == "/s2l/camera/markers":
                frames.append(msg)
            elif c.topic == "/s2l/servo/state":
                joints.append(msg)
    n_samples = len(specs) * nstep
    assert len(blocks) == n_samples // 20
    idx = np.array([b.first_sample_index for b in blocks])
    np.testing.assert_array_equal(idx, np.arange(0, n_samples, 20))  # continuous
    b0 = blocks[0]
    assert b0.num_samples == 20 and b0.unit == "V" and b0.sample_rate_hz == 1000.0
    assert list(b0.channel_names) == bend.gauge_channel_names() and len(b0.data) == 20 * 12
    assert stamp_to_ns(b0.header) == bend.epoch_ns
    # events: 3 per trial, in order, with labels
    assert [e.kind for e in events] == [0, 1, 2] * len(specs)
    assert [e.label for e in events[::3]] == [s.label for s in specs]
    assert all(e.container == "cross" for e in events)
    # the readout window SHAKE_END .. WINDOW_END holds 3000 samples per channel
    data = np.concatenate([np.asarray(b.data).reshape(20, 12) for b in blocks])
    t_samp = bend.epoch_ns + np.arange(len(data)) * 1_000_000
    for k in range(len(specs)):
        t0 = stamp_to_ns(events[3 * k + 1].header)
        t1 = stamp_to_ns(events[3 * k + 2].header)
        win = data[(t_samp >= t0) & (t_samp < t1)]
        assert win.shape == (3000, 12)
    # markers at 30 Hz, servo state >= 50 Hz
    assert [f.marker_ids[0] for f in frames[:1]] == ["m00"] and len(frames[0].xy) == 38
    assert np.all(np.diff([f.frame_index for f in frames]) == 1)
    span = len(specs) * nstep / 1000.0
    assert len(frames) == pytest.approx(span * 30, abs=2)
    assert list(joints[0].name) == ["shake", "bend_left", "bend_right", "gripper"]
    assert len(joints) >= 50 * span - 1


def test_bag_reads_back_with_mcap_reader(small_bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out, specs, res = small_bag
    (mcap_file,) = out.glob("*.mcap")
    n = {}
    last = None
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for _, channel, _, msg in reader.iter_decoded_messages():
            n[channel.topic] = n.get(channel.topic, 0) + 1
            if channel.topic == "/s2l/sim/truth":
                last = msg
    assert n == res.counts
    assert last.container == "cross" and last.label == specs[-1].label
    assert math.isfinite(last.tilt_deg) and last.com_world.z < 0


def test_cli_generate_and_errors(tmp_path, capsys):
    out = tmp_path / "bar"
    rc = cli.main(["generate", "--arm", "bending", "--container", "bar", "--mass", "60",
                   "--positions", "-3", "+3", "--trials", "1", "--seed", "1", "--out", str(out),
                   "--no-progress"])
    assert rc == 0 and (out / "metadata.yaml").exists() and (out / "sim_params.yaml").exists()
    from rosbags.highlevel import AnyReader
    with AnyReader([out]) as r:
        labels = [r.deserialize(raw, c.msgtype).label for c, _, raw in r.messages()
                  if c.topic == "/s2l/trial/events"]
    assert labels == ["-3"] * 3 + ["+3"] * 3
    # bad parameters: clear errors, exit code 2
    for argv, msg in (
        (["generate", "--container", "bar", "--mass", "-5", "--out", str(tmp_path / "x")], "mass"),
        (["generate", "--container", "bar", "--positions", "+4", "--grasp-cell", "2", "--out",
          str(tmp_path / "y")], "outside the bar"),
        (["generate", "--container", "cross", "--positions", "coor7", "--out", str(tmp_path / "z")],
         "not on the cross"),
        (["generate", "--container", "bar", "--mass", "60", "--out", str(out)], "already exists"),
    ):
        assert cli.main(argv + ["--no-progress"]) == 2
        assert msg in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["generate", "--container", "box", "--out", str(tmp_path / "w")])
    # a rig whose physics diverges (too large a step): one line, exit 2, no half-written bag
    assert cli.main(["params", "--arm", "bending"]) == 0
    bad = tmp_path / "unstable.yaml"
    bad.write_text(capsys.readouterr().out.replace("physics_dt: 0.002", "physics_dt: 0.003"))
    assert "physics_dt: 0.003" in bad.read_text()
    argv = ["generate", "--container", "bar", "--mass", "60", "--positions", "+3", "--trials", "1",
            "--params", str(bad), "--out", str(tmp_path / "v"), "--no-progress"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "diverged" in err and "physics_dt = 3 ms" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "v").exists()


def test_bad_parameters_raise_clear_errors(bend):
    with pytest.raises(SimParamError, match="mass"):
        TrialSpec.make("bar", -1, "+1")
    with pytest.raises(SimParamError, match="unknown container"):
        TrialSpec.make("jar", 20, "+1")
    with pytest.raises(SimParamError, match="unknown container"):
        RigModel(bend, "jar")
    with pytest.raises(SimParamError, match="outside the bar"):
        TrialSpec.make("bar", 20, "+3", grasp_cell=2)
    with pytest.raises(SimParamError, match="whole number"):
        TrialSpec.make("bar", 20, "1.5")
    with pytest.raises(SimParamError, match="unknown arm variant"):
        SimParams.default("tentacle")
    p = bend.copy()
    p.arm.bend_stiffness = -1.0
    with pytest.raises(SimParamError, match="bend_stiffness"):
        p.validate()
    with pytest.raises(SimParamError, match="unknown parameter"):
        SimParams.from_dict({"arm": {"n_modulez": 3}})


# ------------------------------------------------------------------------------ step-wise API
def test_stepper_grasp_shake_regrasp(bend):
    sim = RigSim(bend, "bar", seed=0, noise=False)
    sim.set_object(60, "+4")
    sim.set_targets(gripper=sim.gripper_closed)
    out = sim.step(4000)   # the grasp's swing (~0.8 Hz, a 2-3 s ringdown) has decayed to ~1 deg
    assert sim.holding and out.gauges.shape == (4000, 12) and out.first_sample_index == 0
    assert len(out.frames) in (120, 121) and out.frames[0].xy.shape == (38,)
    first = sim.truth()
    assert first["label"] == "+4" and first["tilt_deg"] == pytest.approx(43.15, abs=2.0)
    ev = sim.start_impulse()
    assert ev.shake_end_sample - ev.shake_start_sample == 200
    out = sim.step(400)
    assert out.first_sample_index == 4000
    assert np.max(np.abs(out.servo)) >= 0  # servo state exists
    sim.set_targets(gripper=0.0)
    sim.step(400)
    assert not sim.holding
    sim.grasp_cell += bend.regrasp_cells
    sim.set_targets(gripper=sim.gripper_closed)
    sim.step(4000)
    second = sim.truth()
    assert second["label"] == "+2"
    assert second["tilt_deg"] == pytest.approx(21.51, abs=2.0)
    # the side servos bend the arm toward their side (lowest module's bend_y changes sign); the
    # module's total bending (elastic + creep hinge, what its gauges see)
    n = bend.arm.n_modules
    total_bend_y = lambda: sim.d.sensordata[sim.rig.layout.joints][3 * (n - 1) + 1]  # noqa: E731
    rest = total_bend_y()
    sim.set_targets(bend_left=1.2)
    sim.step(1500)
    left = total_bend_y()
    sim.set_targets(bend_left=0.0, bend_right=1.2)
    sim.step(2500)
    right = total_bend_y()
    # each side moves the lowest module's bend its way (its creases are elastic; the creeping
    # top modules take the larger share of the pull's long-term bending)
    assert left - rest > 0.01 and rest - right > 0.01, (rest, left, right)


def test_rendering_or_clear_unavailable(bend):
    ok, why = rendering_available()
    sim = RigSim(SimParams.default("camera"), "cross", seed=0, noise=False)
    if not ok:
        from s2l_drivers.sim.sensors import RenderUnavailable
        with pytest.raises(RenderUnavailable):
            sim.render()
        pytest.skip(f"rendering unavailable: {why}")
    from s2l_drivers.sim.sensors import find_markers
    out = sim.step(1)
    img = sim.render()
    sim.close()
    assert img.shape == (480, 640, 3)
    found = find_markers(img)
    proj = out.frames[0].xy.reshape(-1, 2)
    # the pinhole projection matches the rendered emissive markers
    d = np.linalg.norm(found[:, None, :] - proj[None, :, :], axis=2)
    assert len(found) >= 15
    assert np.median(d.min(axis=1)) < 2.0

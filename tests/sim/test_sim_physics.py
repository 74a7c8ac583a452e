"""Physics sanity of the simulated rig (real MuJoCo physics, no mocks)."""

from __future__ import annotations

import numpy as np
import pytest

from s2l_drivers.sim.batch import BatchSimulator
from s2l_drivers.sim.model import RigModel
from s2l_drivers.sim.params import CROSS_DIRECTIONS, SimParams, TrialSpec
from s2l_drivers.sim.physics import linear_modes, rest_state, static_tilt_deg


@pytest.fixture(scope="module")
def bend_params():
    return SimParams.default("bending")


@pytest.fixture(scope="module")
def cross_rig(bend_params):
    return RigModel(bend_params, "cross")


def module_bend(rig, spec):
    """(n_modules, 3) total bend_x, bend_y, twist at rest (elastic + creep hinge: what the gauges see)."""
    _, d, _ = rest_state(rig, spec)
    return d.sensordata[rig.layout.joints].reshape(-1, 3).copy()


@pytest.mark.parametrize("label", ["coor1", "coor2", "coor3", "coor4"])
def test_static_bending_bias_points_toward_com(cross_rig, label):
    empty = module_bend(cross_rig, TrialSpec.make("cross", 0, label))
    q = module_bend(cross_rig, TrialSpec.make("cross", 100, label)) - empty
    # bending direction of a module: the direction its lower end is rotated down toward
    # (rotation vector (tx, ty) rotated by -90 deg: (ty, -tx))
    d = np.stack([q[:, 1], -q[:, 0]], axis=1)
    u = np.array(CROSS_DIRECTIONS[label])
    along = d @ u
    across = d @ np.array([-u[1], u[0]])
    # the arm hangs like a chain: the modules below the top bend toward the COM, more the lower
    # they are among modules of the same (long-term) compliance: the creeping top
    # arm.n_creep_modules and the elastic ones below; the top module, nearly unloaded once the
    # chain swings the COM under the mount, may counter-bend a little (an S shape)
    nc = cross_rig.params.arm.n_creep_modules
    assert np.all(along[1:] > 1e-3), (label, d)
    assert np.all(np.diff(along[:nc]) > 0) and np.all(np.diff(along[nc:]) > 0), (label, d)
    assert abs(along[0]) < along[1:].min(), (label, d)
    assert np.all(np.abs(across) < 0.05 * along.max()), (label, d)


@pytest.mark.parametrize("axis_deg, rtol", [(90.0, 1e-6), (None, 5e-3)])
def test_static_bias_mirror_symmetric(bend_params, axis_deg, rtol):
    """coor1 and coor3 are mirror images (x -> -x). Exact when the shake axis is the y axis;
    with the default 60 deg shake axis the servo's own compliance couples in slightly."""
    p = bend_params.copy()
    if axis_deg is not None:
        p.arm.shake_axis_deg = axis_deg
    rig = RigModel(p, "cross")
    q1 = module_bend(rig, TrialSpec.make("cross", 60, "coor1"))
    q3 = module_bend(rig, TrialSpec.make("cross", 60, "coor3"))
    # mirror x -> -x: bend_y and twist flip sign, bend_x is unchanged
    scale = np.abs(q1).max()
    np.testing.assert_allclose(q1[:, 1], -q3[:, 1], rtol=rtol, atol=rtol * scale)
    np.testing.assert_allclose(q1[:, 2], -q3[:, 2], rtol=rtol, atol=rtol * scale)
    np.testing.assert_allclose(q1[:, 0], q3[:, 0], rtol=rtol, atol=rtol * scale)
    t1 = static_tilt_deg(rig, TrialSpec.make("cross", 60, "coor1"))
    t3 = static_tilt_deg(rig, TrialSpec.make("cross", 60, "coor3"))
    assert t1 > 5 and t1 == pytest.approx(-t3, rel=rtol)


def test_heavier_payload_lowers_dominant_frequency(cross_rig, bend_params):
    f = {}
    for m in (20, 100):
        mm, d, q = rest_state(cross_rig, TrialSpec.make("cross", m, "coor1"))
        fr, tau = linear_modes(cross_rig, mm, d, q)
        f[m] = fr
        band = fr[(fr > 0.5) & (fr < 10.0)]
        assert len(band) >= 4, fr  # modes in the 1-10 Hz range
    # the lowest (pendulum) mode and the four lowest modes on average are lower (with the creep
    # hinges the 100 g cross rests more bent and its grasp mode veers up past the second
    # pendulum mode, so not every one of the four is lower; the signal's centroid below is)
    assert f[100][0] < f[20][0], (f[20][:4], f[100][:4])
    assert f[100][:4].mean() < f[20][:4].mean(), (f[20][:4], f[100][:4])
    # and in the simulated signal: the power-weighted mean frequency of the gauge ringdown
    with BatchSimulator(bend_params, "cross", nthread=1) as sim:
        tr = sim.simulate([TrialSpec.make("cross", m, "coor1") for m in (20, 100)], seed=0, nominal=True,
                          sensors=("gauges",))
    cent = []
    for t in tr:
        g = t.window_gauges().astype(float)
        g = g - g.mean(0)
        spec = (np.abs(np.fft.rfft(g, n=1 << 15, axis=0)) ** 2).sum(1)
        fr = np.fft.rfftfreq(1 << 15, 1e-3)
        sel = (fr > 0.5) & (fr < 15)
        cent.append(float((spec[sel] * fr[sel]).sum() / spec[sel].sum()))
        assert 1.0 < fr[sel][np.argmax(spec[sel])] < 10.0  # dominant ringdown mode in 1-10 Hz
    assert cent[1] < cent[0] - 0.2, cent


def test_ringdown_decays_over_two_to_three_seconds(bend_params):
    with BatchSimulator(bend_params, "cross", nthread=1) as sim:
        (t,) = sim.simulate([TrialSpec.make("cross", 60, "coor1")], seed=0, nominal=True,
                            sensors=("gauges",))
    g = t.window_gauges().astype(float)
    g = g - g[-300:].mean(0)

    def rms(a, b):
        return float(np.sqrt((g[int(a * 1000):int(b * 1000)] ** 2).mean()))

    r0, r2, r3 = rms(0.0, 0.5), rms(2.0, 2.5), rms(2.5, 2.9)
    assert r0 > 0.05  # the shake excites a clearly visible response [V]
    assert r2 < 0.2 * r0  # decayed after 2 s
    assert r2 > 0.002 * r0  # ... but still ringing (not critically damped)
    assert r3 < r2


def test_bar_tilts_toward_heavy_side_and_less_after_regrasp(bend_params):
    rig = RigModel(bend_params, "bar")
    first = static_tilt_deg(rig, TrialSpec.make("bar", 60, "+4"))
    mirror = static_tilt_deg(rig, TrialSpec.make("bar", 60, "-4"))
    shift = bend_params.regrasp_cells
    regrasp = static_tilt_deg(rig, TrialSpec.make("bar", 60, f"{4 - shift:+g}", grasp_cell=shift))
    # +x end (heavy side) lower -> positive tilt; the paper's demo 43.15 -> 21.51 deg
    assert first == pytest.approx(43.15, abs=0.3)
    assert regrasp == pytest.approx(21.51, abs=0.3)
    assert mirror == pytest.approx(-first, abs=0.01)  # exact up to the 60 deg shake axis
    assert 0 < static_tilt_deg(rig, TrialSpec.make("bar", 60, "+1")) < regrasp
    # heavier payload, more tilt; empty bar level
    assert static_tilt_deg(rig, TrialSpec.make("bar", 100, "+4")) > first
    assert abs(static_tilt_deg(rig, TrialSpec.make("bar", 0, "0"))) < 1e-3


def test_payload_is_only_a_mass_body(bend_params):
    """Nothing label-dependent in the signal path: a massless payload at coor1 or at coor3 is
    physically the same rig, so trial i gives bit-identical sensor data under either label."""
    with BatchSimulator(bend_params, "cross", nthread=1) as sim:
        tr = sim.simulate([TrialSpec.make("cross", 0, lab) for lab in ("coor1", "coor3")], seed=5,
                          first_index=0)
        tr2 = sim.simulate([TrialSpec.make("cross", 0, "coor3")], seed=5, first_index=0)
    np.testing.assert_array_equal(tr[0].gauges, tr2[0].gauges)
    np.testing.assert_array_equal(tr[0].markers_xy, tr2[0].markers_xy)


def test_viscoelastic_creep_drifts_toward_the_static_bias(bend_params):
    """The origami creeps under the payload's constant moment (standard linear solid: creep
    hinges in series with the bending hinges). The payload was loaded timing.load_age_s before
    the trial, so the gauges keep drifting slowly in the direction of the static bias: the late
    window mean lies beyond the early one, proportional to the load (none for the empty bar)."""
    assert bend_params.arm.creep_fraction > 0
    rig = RigModel(bend_params, "bar")
    nc = bend_params.arm.n_creep_modules
    assert rig.creep_qpos is not None and rig.creep_qpos.shape == (nc, 2)
    with BatchSimulator(bend_params, "bar", nthread=1) as sim:
        tr = sim.simulate([TrialSpec.make("bar", m, l) for m, l in ((0, "0"), (60, "+3"), (60, "-3"))],
                          seed=0, nominal=True, sensors=("gauges",))
    # the gauges of the modules with creep hinges (the top arm.n_creep_modules, 3 gauges each)
    ch = slice(0, 3 * nc)
    g = [t.window_gauges().astype(float)[:, ch] for t in tr]
    bias = [x.mean(0) - g[0].mean(0) for x in g]
    drift = [x[-1000:].mean(0) - x[:1000].mean(0) for x in g]
    # the empty bar's late - early difference is the ringdown's own residual (the ~1 Hz swing
    # does not average out over 1 s); the creep adds to it, toward the bias, in proportion to it
    creep = [d - drift[0] for d in drift]
    for k in (1, 2):
        c = np.argmax(np.abs(bias[k]))  # strongest creeping channel
        assert creep[k][c] * bias[k][c] > 0, (k, creep[k][c], bias[k][c])
        assert 0.02 < abs(creep[k][c] / bias[k][c]) < 0.5
    # mirror payloads creep by mirror amounts
    c = np.argmax(np.abs(bias[1]))
    assert creep[1][c] == pytest.approx(-creep[2][c], rel=0.2)
    # no creep hinges at creep_fraction = 0 (the elastic rig of earlier versions)
    p0 = bend_params.copy()
    p0.arm.creep_fraction = 0.0
    r0 = RigModel(p0, "bar")
    assert r0.creep_qpos is None and r0.model.nq == rig.model.nq - 2 * nc


def _creep_after_loading(params, times_s):
    """The top module's creep hinge (about the bar's tilt axis) at ``times_s`` after the whole
    load of 60 g at o = +3 comes on the arm at once, from the unloaded rest pose."""
    import mujoco

    with BatchSimulator(params, "bar", nthread=1) as sim:
        spec = TrialSpec.make("bar", 60, "+3", params=params)
        m = sim.rig.trial_model(spec)
        d = mujoco.MjData(m)
        d.qpos[:] = sim.rest_pose(m, spec, holding=False)
        static = sim.rest_pose(m, spec, holding=True)
        d.ctrl[:] = sim.rest_ctrl()
    j = int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "creep_y_1")])
    out, k = [], 0
    for t in times_s:
        while k * m.opt.timestep < t - 1e-12:
            mujoco.mj_step(m, d)
            k += 1
        out.append(float(d.qpos[j]))
    return np.array(out), float(static[j])


def test_the_creases_still_creep_through_the_window(bend_params):
    """The lift's swing loads the creases with several times the static moment for half a second;
    with the creases' retardation time (10 s) they have not crept out by the window (1.3-4.3 s
    after the grasp) but keep creeping toward the static angle through it, so the summary's
    late - early drift is the payload's creep. (With a 3.9 s retardation time, the previous
    calibration's, and the same creep fraction the hinge is past its static angle 1.5 s after the
    grasp and creeps back through the window: the swing's recovery.)"""
    q, static = _creep_after_loading(bend_params, (1.5, 3.0, 4.5))
    assert static > 0
    assert q[0] < 0.8 * static                 # not crept out when the window starts
    assert q[2] - q[0] > 0.25 * static         # and still creeping through it
    fast = bend_params.copy()
    fast.arm.creep_tau_s = 3.9
    qf, _ = _creep_after_loading(fast, (1.5, 4.5))
    assert qf[0] > static and qf[1] < qf[0]   # past its static angle, creeping back: recovery


def test_chord_equilibrium_matches_newton(bend_params):
    """BatchSimulator solves each trial's rest pose by chord Newton with the nominal rig's
    Jacobian; it must land on the same equilibrium as the full Newton solve."""
    from s2l_drivers.sim.model import equilibrium_jacobian, static_equilibrium, static_equilibrium_chord
    from s2l_drivers.sim.variability import build_draws, trial_draws

    import mujoco

    rig = RigModel(bend_params, "bar")
    spec = TrialSpec.make("bar", 60, "+3")
    d = mujoco.MjData(rig.model)
    ctrl = rig.ctrl_from_servo(0.0, 0.0, 0.0, bend_params.arm.gripper_closed_angle)
    m0 = rig.trial_model(spec)
    q0 = static_equilibrium(m0, d, ctrl)
    j0 = equilibrium_jacobian(m0, d, ctrl, q0)
    dr = trial_draws(bend_params, build_draws(bend_params), 7, 3)
    m = rig.trial_model(spec, dr.stiffness_scale, dr.grasp_scale, dr.grasp_offset, dr.yaw_rad)
    np.testing.assert_allclose(static_equilibrium_chord(m, d, ctrl, q0, j0),
                               static_equilibrium(m, d, ctrl, qpos0=q0), atol=1e-8)


def _shaft_during_the_impulse(params, seconds: float = 0.4):
    """The live rig holding the bar, shaken once: the shake shaft's (velocity, angle) at every
    physics step from SHAKE_START for ``seconds``, and the largest drive torque seen."""
    from s2l_drivers.sim.stepper import RigSim

    import mujoco
    r = params.timing.samples_per_step
    sim = RigSim(params, "bar", seed=0, noise=False)
    sim.set_object(60, "+3")
    sim.set_targets(gripper=sim.gripper_closed)
    sim.step(1000)
    sim.start_impulse()
    jnt = mujoco.mj_name2id(sim.m, mujoco.mjtObj.mjOBJ_JOINT, "shake")
    dof, adr = int(sim.m.jnt_dofadr[jnt]), int(sim.m.jnt_qposadr[jnt])
    v, q, torque = [], [], 0.0
    for _ in range(int(round(seconds * 1000)) // r):
        sim.step(r)              # one physics step
        v.append(sim.d.qvel[dof])
        q.append(sim.d.qpos[adr])
        torque = max(torque, abs(float(sim.d.actuator_force[0])))
    return np.array(v), np.array(q), torque


def test_the_shake_servo_moves_without_step_rate_chatter(bend_params):
    """The shake servo's damping is its motor's back-EMF as joint damping, which the integrator
    treats implicitly: during and after the impulse the shaft's velocity changes sign only as the
    motion does (a few times), not at every physics step as an explicit velocity gain on the
    servo's small effective inertia did (500 Hz chatter at 1 ms, the drive banging between its
    torque limits)."""
    v, _, torque = _shaft_during_the_impulse(bend_params)
    flips = int(np.sum(np.sign(v[1:]) != np.sign(v[:-1])))
    assert flips < 20, flips
    assert torque <= bend_params.arm.shake_torque + 1e-9


def test_the_shake_servo_is_limited_by_its_no_load_speed(bend_params):
    """Stall torque against back-EMF damping: with the drive saturated the shaft cannot turn
    faster than the servo's no-load speed; the fixed impulse drives it close to that speed, and
    the shaft throws to about the commanded angle (a hobby servo overshoots a little)."""
    import math

    a, t = bend_params.arm, bend_params.timing
    assert a.shake_back_emf_damping == pytest.approx(a.shake_torque / a.shake_speed)
    v, q, _ = _shaft_during_the_impulse(bend_params, 0.3)
    assert 0.6 * a.shake_speed < np.max(np.abs(v)) <= 1.02 * a.shake_speed
    commanded = math.radians(t.impulse_amplitude_deg)
    assert 0.9 * commanded < np.max(q) < 1.25 * commanded


def test_physics_dt_is_a_whole_number_of_samples():
    from s2l_drivers.sim.params import SimParamError
    p = SimParams.default("bending")
    p.timing.physics_dt = 0.0015
    with pytest.raises(SimParamError, match="physics_dt"):
        p.validate()


def test_gauge_coordinates_are_the_gauge_sensors(bend_params):
    """The gauges are read from the joint state (so that samples between physics steps can be
    interpolated): the linear map must give what MuJoCo's jointpos/tendonpos sensors give."""
    import mujoco
    rig = RigModel(bend_params, "bar")
    m = rig.trial_model(TrialSpec.make("bar", 60, "+2"))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    d.qpos[:] = rng.normal(0, 0.1, m.nq)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(rig.gauge_coordinates(d.qpos), d.sensordata[rig.layout.joints], atol=1e-12)


def test_samples_between_physics_steps_follow_the_1_ms_physics(bend_params):
    """The 2 ms physics with interpolated 1 ms samples gives the ringdown of a 1 ms physics run
    to within a few per cent of the signal (the integrator's own error dominates)."""
    p1 = bend_params.copy()
    p1.timing.physics_dt = p1.timing.timestep
    out = []
    for p in (bend_params, p1):
        with BatchSimulator(p, "bar", nthread=1) as sim:
            (t,) = sim.simulate([TrialSpec.make("bar", 60, "+3")], seed=0, nominal=True)
        out.append((t.window_gauges().astype(float), t.window_markers().astype(float), t.static_tilt_deg))
    (g2, m2, tilt2), (g1, m1, tilt1) = out
    assert bend_params.timing.samples_per_step == 2
    assert np.sqrt(np.mean((g2 - g1) ** 2)) < 0.05 * g1.std(0).mean()
    assert np.nanmax(np.abs(m2 - m1)) < 0.5    # px
    assert tilt2 == pytest.approx(tilt1, abs=0.05)


@pytest.mark.parametrize("container, mass_g, label", [("bar", 60, "+4"), ("bar", 60, "-4"),
                                                      ("cross", 100, "coor1"), ("cross", 100, "coor3")])
def test_the_side_tendons_stay_slack_while_the_arm_holds_and_rings(bend_params, container, mass_g, label):
    """With the side servos at 0 neither Kevlar tendon may go taut: grasp, lift, shake and the
    whole ringdown of the largest moments the tasks use. A taut tendon is a hard stop that clamps
    the arm's bending (at 4 mm of slack it did from o = +3 on the bar, and flattened the response)."""
    from s2l_drivers.sim.stepper import RigSim
    sim = RigSim(bend_params, container, seed=0, noise=False)
    sim.set_object(mass_g, label)
    slack_end = sim.rig.tendon_rest[:2] + bend_params.arm.tendon_slack   # taut beyond this length
    longest = np.full(2, -np.inf)
    sim.set_targets(gripper=sim.gripper_closed)
    for _ in range(150):                       # grasp + lift + 1.5 s of swing and creep
        sim.step(10)
        longest = np.maximum(longest, sim.d.ten_length[:2])
    sim.start_impulse()
    for _ in range(320):                       # the shake and the 3 s ringdown
        sim.step(10)
        longest = np.maximum(longest, sim.d.ten_length[:2])
    sim.close()
    assert np.all(longest < slack_end - 1e-3), (longest - slack_end)


def test_the_bias_grows_with_the_offset_out_to_the_last_cell(bend_params):
    """Task III extrapolates from o = +-3 to +4: the arm's window-mean response must still grow
    from +3 to +4 (the cos(tilt) lever makes it sublinear, but no hard stop may flatten it): the
    last cell's step is at least half the mean step of the cells before it."""
    labels = ["0", "+1", "+2", "+3", "+4"]
    with BatchSimulator(bend_params, "bar", nthread=1) as sim:
        trials = sim.simulate([TrialSpec.make("bar", 60, lab) for lab in labels], seed=1, nominal=True,
                              sensors=("gauges",))
    means = np.array([t.window_gauges().astype(float).mean(axis=0) for t in trials])
    dist = np.linalg.norm(means - means[0], axis=1)
    assert np.all(np.diff(dist) > 0), dist
    assert dist[4] - dist[3] > 0.5 * dist[3] / 3, dist


def test_a_diverging_physics_is_an_error_not_garbage(bend_params):
    """MuJoCo resets a diverged state and goes on; the simulator must say so. At 3 ms the lightly
    damped torsion (118 Hz) is unstable: batch and step-wise simulation both refuse, naming the
    step. (At the default 2 ms every other test runs without a reset.)"""
    from s2l_drivers.sim.params import SimParamError
    from s2l_drivers.sim.stepper import RigSim
    p = bend_params.copy()
    p.timing.physics_dt = 0.003
    with BatchSimulator(p, "bar", nthread=1) as sim, pytest.raises(SimParamError, match="physics_dt = 3 ms"):
        sim.simulate([TrialSpec.make("bar", 60, "+3")], seed=0)
    sim = RigSim(p, "bar", seed=0, noise=False)
    sim.set_object(60, "+3")
    sim.set_targets(gripper=sim.gripper_closed)
    with pytest.raises(SimParamError, match="diverged"):
        sim.step(3000)
        sim.start_impulse()
        sim.step(3000)
    sim.close()

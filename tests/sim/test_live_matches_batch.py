"""A live trial (RigSim driven the way the live graph drives it) vs batch trials of the same
scenario: the readout window must look like a generated one, and a readout trained on
generated (batch) trials must decode live trials.

"Driven like the live graph", without ROS: s2l_tasks.stepped_twin (the real Sequencer,
TrajectoryPlayer, servo map and board script, on rig_sim's and servo_driver's timing), which
``s2l-demo`` also steps beside every live run.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from s2l_drivers.sim.batch import BatchSimulator, impulse_command
from s2l_drivers.sim.params import SimParams, TrialSpec
from s2l_drivers.sim.stepper import RigSim
from s2l_inference.core import Readout
from s2l_tasks.stepped_twin import PICKUP_MS, stepped_trial

MASS_G = 60.0


def live_trial(params: SimParams, label: str, seed: int):
    """One trial on RigSim as rig_sim + servo_driver + sequencer run it (s2l_tasks.stepped_twin)."""
    return stepped_trial(params, "bar", MASS_G, label, seed)


def dominant_hz(w: np.ndarray) -> np.ndarray:
    x = w - w.mean(axis=0)
    spec = np.abs(np.fft.rfft(x, axis=0))[1:]
    f = np.fft.rfftfreq(len(x), 1e-3)[1:]
    band = f < 20.0   # the arm's modes (the top of the spectrum is the servo's 500 Hz chatter)
    return f[band][np.argmax(spec[band], axis=0)]


@pytest.fixture(scope="module")
def data():
    p = SimParams.default("bending")
    with BatchSimulator(p, "bar") as b:
        train = b.simulate([TrialSpec.make("bar", MASS_G, l) for l in ["-3", "+3"] * 8], seed=2)
        ref = b.simulate([TrialSpec.make("bar", MASS_G, "+3")] * 16, seed=5)
    live = {lab: [live_trial(p, lab, s) for s in (7, 8)] for lab in ("+3", "-3", "+4")}
    return p, train, ref, live


def test_live_shake_starts_at_shake_start_like_the_batch_impulse(data):
    p, _, ref, live = data
    for tr in live["+3"] + live["-3"]:
        t, a = tr.shake.T
        s0 = tr.events["SHAKE_START"]
        moving = t[a > 0.01]
        # the servo starts the draw's servo latency after SHAKE_START, as in the batch (to the
        # trace's 5 ms sampling and the first ~1 ms of slew below 0.01 rad), never before it
        lag = moving[0] - s0 - tr.draws.latency_s
        assert 0.0 <= lag <= PICKUP_MS * 1e-3 + 0.002, (moving[0] - s0, tr.draws.latency_s)
        # +14 deg for 70 ms then back: out of the rest (> 0.01 rad) for ~70 + 39 ms, and exactly
        # as long as the batch impulse of this grasp's draws (the board times it, not the host)
        up = moving[-1] - moving[0]
        own_up = np.ptp(np.flatnonzero(impulse_command(p, tr.draws, p.timing.nstep)[0] > 0.01)) * 1e-3
        assert abs(up - own_up) <= PICKUP_MS * 1e-3 + 1e-9, (up, own_up)   # the trace's 5 ms sampling
        batch_up = np.array([np.ptp(np.flatnonzero(impulse_command(p, d.draws, d.nstep)[0] > 0.01)) * 1e-3
                             for d in ref])   # the batch's servo shaft profile
        assert batch_up.min() - 0.01 <= up <= batch_up.max() + 0.01, (up, batch_up)


def test_live_window_statistics_fall_within_the_batch_spread(data):
    _, _, ref, live = data
    W = np.stack([d.window_gauges().astype(float) for d in ref])
    mean, std = W.mean(axis=1), W.std(axis=1)
    # the window mean without the trial's random bridge offsets (0.33 V per channel, which
    # dominate the raw spread): what the arm's pose contributes, a much tighter spread
    pose = mean - np.stack([d.draws.gauge_offset for d in ref])
    freq = np.stack([dominant_hz(w) for w in W])
    for tr in live["+3"]:
        w = tr.window
        z_mean = (w.mean(axis=0) - mean.mean(axis=0)) / mean.std(axis=0)
        z_pose = (w.mean(axis=0) - tr.offset - pose.mean(axis=0)) / pose.std(axis=0)
        z_std = (w.std(axis=0) - std.mean(axis=0)) / std.std(axis=0)
        # 12 channels x 2 trials against a 16-trial spread: |z| < 4 is the "within the spread"
        assert np.all(np.abs(z_mean) < 4.0), np.round(z_mean, 2)
        # batch trials start at their grasp like the live ones (the swing, sag and creep of the
        # grasp-to-shake time are simulated), so the pose is within the batch spread too
        assert np.all(np.abs(z_pose) < 4.0), np.round(z_pose, 2)
        assert np.all(np.abs(z_std) < 4.0), np.round(z_std, 2)
        f = dominant_hz(w)
        assert np.all((f >= freq.min(axis=0) - 0.34) & (f <= freq.max(axis=0) + 0.34)), (f, freq)


def test_readout_trained_on_batch_decodes_live_trials(data):
    _, train, ref, live = data
    ro = Readout("summary").fit_labels([d.window_gauges().astype(float) for d in train],
                                       [d.spec.label for d in train], "bar")
    y_batch = ro.predict([d.window_gauges().astype(float) for d in ref])[:, 0]
    for lab, trials in ((k, v) for k, v in live.items() if k in ("+3", "-3")):
        y = ro.predict([tr.window for tr in trials])[:, 0]
        decoded = ro.decode(ro.predict([tr.window for tr in trials]), candidates=["-3", "+3"]).labels
        assert list(decoded) == [lab] * len(trials), (lab, y)
        if lab == "+3":   # as far from the decision boundary as the batch trials are
            assert y.min() > np.percentile(y_batch, 5) - 2 * y_batch.std(), (y, y_batch)


def test_the_unseen_offset_decodes_live_as_in_batch(data):
    """Task III's extrapolation: a readout trained on batch -3/+3 puts live +4 trials where it
    puts batch +4 trials (the same grasp, swing and creep before the shake, both ways)."""
    p, train, _, live = data
    ro = Readout("summary").fit_labels([d.window_gauges().astype(float) for d in train],
                                       [d.spec.label for d in train], "bar")
    with BatchSimulator(p, "bar") as b:
        ref4 = b.simulate([TrialSpec.make("bar", MASS_G, "+4")] * 16, seed=6, sensors=("gauges",))
    y_batch = ro.predict([d.window_gauges().astype(float) for d in ref4])[:, 0]
    y_live = ro.predict([tr.window for tr in live["+4"]])[:, 0]
    lo, hi = y_batch.mean() - 3 * y_batch.std(), y_batch.mean() + 3 * y_batch.std()
    assert np.all((y_live > lo) & (y_live < hi)), (y_live, y_batch)
    assert np.all(y_live > 0), y_live   # the heavy side (how far: make paper, make demo-check)


def test_nominal_live_trial_is_the_batch_trial():
    """Without variability a step-wise trial (grasp, lift, 1 s to the shake, impulse) and a batch
    trial of the same spec are the same physics: the batch starts at its grasp too, takes the
    weight on in the same lift stages and simulates the swing and creep before the shake."""
    p = SimParams.default("bending")
    with BatchSimulator(p, "bar") as b:
        (bt,) = b.simulate([TrialSpec.make("bar", MASS_G, "+4", params=p)], seed=0, nominal=True,
                           sensors=("gauges",))
    wb = bt.window_gauges().astype(float)
    sim = RigSim(p, "bar", seed=0, noise=False)
    sim.set_object(MASS_G, "+4")
    sim.step(2000)
    sim.set_targets(gripper=sim.gripper_closed)
    while not sim.holding:
        sim.step(1)
    sim.step(int(round((p.timing.load_age_s + p.timing.rest_s) / sim.dt)))
    ev = sim.start_impulse()
    out = sim.step(ev.window_end_sample - sim.sample + 5)
    sim.close()
    i0 = ev.shake_end_sample - out.first_sample_index
    wl = out.gauges[i0:i0 + 3000].astype(float)
    # the same physics on the same 2 ms grid; what differs is the live gripper still closing
    # after the grasp (the batch jaw starts closed): per-channel means within 20 mV, stds within
    # 3 %, and sample by sample within 10 % of the signal's spread
    np.testing.assert_allclose(wl.mean(axis=0), wb.mean(axis=0), atol=0.02)
    np.testing.assert_allclose(wl.std(axis=0), wb.std(axis=0), rtol=0.03)
    assert np.sqrt(np.mean((wl - wb) ** 2)) < 0.1 * wb.std(axis=0).mean()


def test_the_lift_hands_the_weight_over_in_stages():
    t = SimParams.default("bending").timing
    n = int(round(t.lift_s / t.timestep))
    s = t.lift_support(np.arange(n + 5))
    assert s[0] == pytest.approx(7 / 8) and s[n - 1] == 0.0 and np.all(s[n:] == 0.0)
    assert np.all(np.diff(s) <= 0) and len(np.unique(s)) == 8


def test_the_rig_measures_how_long_the_shake_command_stayed_out():
    """RigSim times the shake servo's command from leaving its rest to coming back (what rig_sim
    reports as last_shake_out_ms and make demo-check prints): the impulse the rig received."""
    p = SimParams.default("bending")
    sim = RigSim(p, "bar", seed=0, noise=False)
    assert math.isnan(sim.last_shake_out_s)
    sim.step(10)
    sim.set_targets(shake=math.radians(14.0))
    sim.step(70)
    sim.set_targets(shake=math.radians(14.0) * 0.999)   # still out: not an end
    sim.step(15)
    assert math.isnan(sim.last_shake_out_s)
    sim.set_targets(shake=0.0)
    sim.close()
    assert sim.last_shake_out_s == pytest.approx(0.085)

"""A live trial (RigSim driven the way the live graph drives it) vs batch trials of the same
scenario: the readout window must look like a generated one, and a readout trained on
generated (batch) trials must decode live trials.

"Driven like the live graph", without ROS: the real Sequencer (ticked at 50 Hz) sends the
primitives' trajectories stamped MOTION_LEAD_S ahead; servo_driver's TrajectoryPlayer samples
them at its 100 Hz control rate; the servo map turns angles into quarter-us pulses; rig_sim
picks the board's pulses up every clock_period_ms (5 ms) and feeds them to RigSim.set_targets.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from s2l_drivers.servo_bus import TrajectoryPlayer
from s2l_drivers.servo_map import load_servo_map
from s2l_drivers.sim.batch import BatchSimulator, impulse_command
from s2l_drivers.sim.params import SimParams, TrialSpec
from s2l_drivers.sim.stepper import RigSim
from s2l_inference.core import Readout
from s2l_tasks.primitives import load_primitives
from s2l_tasks.sequencer import PublishEvent, SendMotion, Sequencer

MASS_G = 60.0
PICKUP_MS = 5          # rig_sim clock_period_ms
CONTROL_S = 0.01       # servo_driver control_rate_hz = 100
TICK_S = 0.02          # sequencer_node tick_rate_hz = 50
ARRIVE_S = 0.002       # DDS delivery of a trajectory


def live_trial(params: SimParams, label: str, seed: int) -> dict:
    """One COLLECT trial (STANDBY .. RINGDOWN) on RigSim as rig_sim + servo_driver + sequencer
    run it; returns the gauges, the events and the shake servo trace."""
    servos = load_servo_map()
    rng = np.random.default_rng(seed + 991)
    sim = RigSim(params, "bar", seed=seed)
    sim.set_object(MASS_G, label)
    seq = Sequencer(load_primitives())
    player = TrajectoryPlayer()
    commanded = {n: s.us_to_angle(s.neutral_us) for n, s in servos.items()}
    pulses = {n: s.neutral_us for n, s in servos.items()}
    t_seq, t_ctl = 0.5 + rng.uniform(0, TICK_S), rng.uniform(0, CONTROL_S)
    inbox, events, chunks, shake = [], {}, [], []
    started = False
    while "SHAKE_END" not in events or sim.time_s < events["SHAKE_END"] + 3.05:
        t = sim.time_s
        while t_seq <= t:
            actions = seq.tick(t_seq) if started else seq.start_collect(t_seq, ["t"])
            started = True
            for a in actions:
                if isinstance(a, SendMotion):
                    inbox.append((t_seq + ARRIVE_S, a))
                elif isinstance(a, PublishEvent):
                    events.setdefault(a.kind, a.stamp)
            t_seq += TICK_S
        while t_ctl <= t:
            for item in [x for x in inbox if x[0] <= t_ctl]:
                a = item[1]
                player.load(list(a.names), list(a.times), [list(p) for p in a.points], a.start, commanded)
                inbox.remove(item)
            target = player.sample(t_ctl)
            for name, angle in (target or {}).items():
                us, _ = servos[name].angle_to_us(angle)
                commanded[name] = servos[name].us_to_angle(us)
                pulses[name] = int(round(us * 4)) / 4.0
            t_ctl += CONTROL_S
        sim.set_targets(**{n: servos[n].us_to_angle(pulses[n]) for n in servos})
        out = sim.step(PICKUP_MS)
        chunks.append(out.gauges)
        shake.append((sim.time_s, float(sim.servo[0])))
    offset = sim.draws.gauge_offset.copy()   # this grasp's per-trial bridge offsets
    sim.close()
    g = np.concatenate(chunks)
    w0 = int(math.ceil(events["SHAKE_END"] / sim.dt - 1e-9))
    return {"window": g[w0:w0 + 3000].astype(float), "events": events, "shake": np.array(shake),
            "offset": offset}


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
        t, a = tr["shake"].T
        s0 = tr["events"]["SHAKE_START"]
        moving = t[a > 0.01]
        # the servo starts within the batch's latency range after SHAKE_START, never before it
        assert 0.0 <= moving[0] - s0 <= p.variability.impulse_latency_max_s + 0.005, moving[0] - s0
        # +14 deg for 70 ms then back: out of the rest (> 0.01 rad) for ~70 + 39 ms, as in the batch
        up = moving[-1] - moving[0]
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
        w = tr["window"]
        z_mean = (w.mean(axis=0) - mean.mean(axis=0)) / mean.std(axis=0)
        z_pose = (w.mean(axis=0) - tr["offset"] - pose.mean(axis=0)) / pose.std(axis=0)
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
        y = ro.predict([tr["window"] for tr in trials])[:, 0]
        decoded = ro.decode(ro.predict([tr["window"] for tr in trials]), candidates=["-3", "+3"]).labels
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
    y_live = ro.predict([tr["window"] for tr in live["+4"]])[:, 0]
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

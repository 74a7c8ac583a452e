"""Simulated bar trials (real MuJoCo data) as the messages the live graph carries.

Trials come from BatchSimulator on one continuous sim clock (sample 0 at params.epoch_ns), so
the blocks, frames and events built here look exactly like rig_sim's or a generated bag's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from s2l_common.blocks import pack
from s2l_common.contract import set_stamp

BLOCK = 20  # samples per SensorBlock, as daq_driver and the sim bags


@dataclass
class SimStreams:
    params: object
    trials: list          # TrialData
    channels: list[str]

    def sample_ns(self, index: int) -> int:
        return self.params.epoch_ns + index * 1_000_000

    def blocks(self, trial, *, skip: set[int] = frozenset(), edit=None):
        """SensorBlocks of a whole trial (3.3 s); `skip` = block numbers not sent (a gap),
        `edit(k, samples)` may alter block k's samples (a copy)."""
        from s2l_msgs.msg import SensorBlock

        for k, b in enumerate(range(0, trial.nstep, BLOCK)):
            if k in skip:
                continue
            samples = trial.gauges[b:b + BLOCK].copy()
            if edit is not None:
                samples = edit(k, samples)
            first = trial.start_sample + b
            msg = SensorBlock(channel_names=self.channels, sample_rate_hz=1000.0,
                              first_sample_index=first, num_samples=samples.shape[0], unit="V")
            set_stamp(msg.header.stamp, self.sample_ns(first))
            msg.header.frame_id = "arm_base"
            msg.data = pack(samples)
            yield msg

    def long_block(self, trial, n: int):
        """One SensorBlock of ``n`` samples from the trial's first sample (its gauge samples
        repeated: valid, unsaturated values), e.g. more than the node's ring holds."""
        from s2l_msgs.msg import SensorBlock

        samples = np.resize(trial.gauges, (n, trial.gauges.shape[1]))
        msg = SensorBlock(channel_names=self.channels, sample_rate_hz=1000.0,
                          first_sample_index=trial.start_sample, num_samples=n, unit="V")
        set_stamp(msg.header.stamp, self.sample_ns(trial.start_sample))
        msg.header.frame_id = "arm_base"
        msg.data = pack(samples)
        return msg, samples

    def frames(self, trial, *, hide: dict | None = None):
        """MarkerFrames of a trial; `hide = {frame_number: marker_number}` makes one invisible."""
        from s2l_msgs.msg import MarkerFrame

        ids = self.params.marker_ids()
        for j in range(len(trial.frame_index)):
            xy = trial.markers_xy[j].copy()
            vis = trial.markers_visible[j].copy()
            if hide and j in hide:
                m = hide[j]
                vis[m] = False
                xy[2 * m:2 * m + 2] = np.nan
            msg = MarkerFrame(frame_index=int(trial.frame_index[j]), marker_ids=ids,
                              xy=xy.astype(np.float32).tolist(), visible=vis.tolist())
            set_stamp(msg.header.stamp, self.sample_ns(trial.start_sample + int(trial.frame_step[j])))
            yield msg

    def event(self, trial, kind: int, trial_id: str, detail: str = ""):
        from s2l_msgs.msg import TrialEvent

        step = {0: trial.shake_start_step, 1: trial.shake_end_step, 2: trial.window_end_step,
                3: trial.window_start_step + 500}[kind]
        msg = TrialEvent(trial_id=trial_id, kind=kind, container="bar",
                         payload_mass_g=float(trial.spec.payload_mass_g), label="", detail=detail)
        set_stamp(msg.header.stamp, self.sample_ns(trial.start_sample + step))
        return msg

    def shake_end_ns(self, trial) -> int:
        return self.sample_ns(trial.start_sample + trial.shake_end_step)


def simulate(labels, seed: int, sensors=("gauges",), mass_g: float = 60.0) -> SimStreams:
    from s2l_drivers.sim.batch import BatchSimulator
    from s2l_drivers.sim.params import SimParams, TrialSpec

    p = SimParams.default("bending")
    with BatchSimulator(p, "bar") as sim:
        trials = sim.simulate([TrialSpec.make("bar", mass_g, lab) for lab in labels], seed=seed,
                              sensors=sensors)
    return SimStreams(p, trials, p.gauge_channel_names())


def bending_trial(streams: SimStreams, tr, *, start: int | None = None, n: int = 3000):
    from s2l_inference.core import Trial

    i0 = tr.window_start_step if start is None else start
    return Trial(tr.gauges[i0:i0 + n], 1000.0, streams.channels, sensing="bending",
                 label=tr.spec.label, trial_id=f"train-{tr.index}")


def camera_trial(streams: SimStreams, tr):
    from s2l_inference.core import Trial
    from s2l_inference.windows import marker_channel_names

    return Trial(tr.window_markers(), 30.0, marker_channel_names(streams.params.marker_ids()),
                 sensing="camera", label=tr.spec.label, trial_id=f"train-{tr.index}")


def train(streams: SimStreams, trials, path, representation="summary", fused=False, calibrate=None,
          window_s=3.0):
    """Fit a bar readout on the trials' windows (``window_s`` from SHAKE_END) and save it to
    `path`; ``calibrate``: the (level, false_alarm) of a confidence calibration on the trials'
    LOO, as s2l-train does it."""
    from s2l_inference.core import Readout, WindowSpec, bar_scheme, leave_one_out

    n = int(round(window_s * 1000))
    data = [(bending_trial(streams, t), camera_trial(streams, t)) if fused else bending_trial(streams, t, n=n)
            for t in trials]
    ro = Readout(representation).fit_labels(data, None, bar_scheme(), window=WindowSpec(window_s, 0.0))
    if calibrate is not None:
        res = leave_one_out(data, None, bar_scheme(), representation=representation)
        ro.calibrate(data, res, level=calibrate[0], false_alarm=calibrate[1])
    ro.save(path)
    return ro

"""Simulated trials -> a rosbag2 MCAP bag that looks exactly like a recording of the rig.

Topics (types in s2l_common.bags.S2L_TOPICS), all stamped on one sim clock that starts at
``params.epoch_ns`` (sample 0) and never stops; trials follow each other back to back:

    /s2l/bending/raw     SensorBlock, 20 samples (20 ms at 1 kHz) per message, sample-major
                         float32 [V], channels gauge_m<k>_<a|b|c>, first_sample_index continuous;
                         header.stamp = first sample, frame_id "rig_sim", log time = block complete
    /s2l/camera/markers  MarkerFrame at 30 Hz, ids m00..m18 top to bottom, frame_id
                         "camera_optical", frame_index continuous
    /s2l/servo/state     sensor_msgs/JointState at 50 Hz: shake, bend_left, bend_right, gripper [rad]
    /s2l/trial/events    TrialEvent SHAKE_START, SHAKE_END (end of the impulse), WINDOW_END
                         (SHAKE_END + window_delay + window) with container, mass and label
    /s2l/sim/truth       SimTruth at 10 Hz: object COM (world), tilt, label, grasp cell
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from s2l_common import bags
from s2l_common.contract import TRIAL_EVENT_KINDS
from s2l_common.labels import BAR_LABELS, CROSS_LABELS
from s2l_common.plain import plain

from .params import SimParams, TrialSpec, check

BLOCK_SAMPLES = 20
SERVO_RATE_HZ = 50.0
TRUTH_RATE_HZ = 10.0
GAUGE_FRAME_ID = "rig_sim"
CAMERA_FRAME_ID = "camera_optical"


def dataset_specs(params: SimParams, container: str, masses_g: Sequence[float],
                  positions: Sequence[str] | None = None, trials_per_position: int = 1,
                  grasp_cell: float = 0.0, radius: str = "outer", order: str = "interleaved",
                  seed: int = 0) -> list[TrialSpec]:
    """The trial list of a dataset.

    order: "interleaved" (for each mass: repetition r of every position, r = 0..n-1),
           "blocked" (all repetitions of a position, then the next) or "shuffled" (seeded).
    """
    check(container in ("cross", "bar"), f"unknown container {container!r}; expected cross or bar")
    check(int(trials_per_position) >= 1, "trials per position must be >= 1")
    check(len(masses_g) >= 1, "give at least one payload mass")
    if positions is None or len(positions) == 0:
        positions = list(CROSS_LABELS if container == "cross" else BAR_LABELS)
        if container == "bar":  # only the offsets that fit on the bar for this grasp
            h = params.container.bar_half_cells
            positions = [p for p in positions if abs(int(p) + grasp_cell) <= h]
    kw = dict(grasp_cell=grasp_cell if container == "bar" else 0.0, radius=radius, params=params)
    specs: list[TrialSpec] = []
    for m in masses_g:
        per = [TrialSpec.make(container, m, pos, **kw) for pos in positions]
        if order == "blocked":
            specs += [s for s in per for _ in range(trials_per_position)]
        elif order in ("interleaved", "shuffled"):
            specs += [s for _ in range(trials_per_position) for s in per]
        else:
            raise ValueError(f"unknown order {order!r}; expected interleaved, blocked or shuffled")
    if order == "shuffled":
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(3,)))
        specs = [specs[i] for i in rng.permutation(len(specs))]
    return specs


def trial_id(params: SimParams, index: int) -> str:
    """The id of a dataset's trial: the sim clock's epoch (UTC) and the trial's index.

    Args:
        params: the rig (its epoch_ns).
        index: the trial's index in the dataset.

    Returns:
        ``<YYYYmmddTHHMMSS>-<index:04d>``, e.g. ``20261201T000000-0007``.
    """
    t0 = _dt.datetime.fromtimestamp(params.epoch_ns / 1e9, tz=_dt.timezone.utc)
    return f"{t0.strftime('%Y%m%dT%H%M%S')}-{index:04d}"


class BagStreamWriter:
    """Writes consecutive TrialData of one rig to a bag, keeping every stream continuous."""

    def __init__(self, writer: bags.BagWriter, params: SimParams):
        self.w = writer
        self.p = params
        self.dt_ns = int(round(params.timing.timestep * 1e9))
        self.channels = params.gauge_channel_names()
        self.rate = params.gauges.rate_hz
        self._buf = np.zeros((0, len(self.channels)), np.float32)
        self._buf_start = 0
        self.marker_ids: list[str] = params.marker_ids()
        self.servo_every = int(round(1.0 / (SERVO_RATE_HZ * params.timing.timestep)))
        self.truth_every = int(round(1.0 / (TRUTH_RATE_HZ * params.timing.timestep)))
        self.next_sample = None
        self.n_trials = 0
        ts = bags.typestore()
        self.T = {k: ts.types[v] for k, v in bags.S2L_TOPICS.items()}
        self.Point = ts.types["geometry_msgs/msg/Point"]

    def stamp(self, sample: int) -> int:
        """The sim-clock stamp of a sample.

        Args:
            sample: the global sample index.

        Returns:
            epoch_ns + sample * timestep [ns].
        """
        return self.p.epoch_ns + sample * self.dt_ns

    def write_trial(self, tr, container: str) -> None:
        """Write one trial's messages to the bag, in the order of their log times.

        The gauge samples are buffered and written as complete 20-sample blocks on the global
        sample grid (a block can span two trials); the camera frames, the servo states (50 Hz),
        the truth (10 Hz) and the trial's three events are written with the trial.

        Args:
            tr: the trial (batch.TrialData); it must start at the sample after the previous one.
            container: "cross" or "bar" (for the truth and event messages).

        Raises:
            ValueError: if tr does not start where the previous trial ended.
        """
        p = self.p
        if self.next_sample is not None and tr.start_sample != self.next_sample:
            raise ValueError(f"trial {tr.index} starts at sample {tr.start_sample}, expected "
                             f"{self.next_sample}: trials must be contiguous on the sim clock")
        self.next_sample = tr.start_sample + tr.nstep
        out: list[tuple[int, int, str, object]] = []  # (log time, seq, topic, msg)
        seq = 0

        def add(t_ns, topic, msg):
            nonlocal seq
            out.append((int(t_ns), seq, topic, msg))
            seq += 1

        S = self.stamp
        H = bags.header
        # gauges: append to the buffer, emit complete blocks on the global 20-sample grid
        if tr.gauges is not None:
            if self._buf.shape[0] == 0:
                self._buf_start = tr.start_sample
            self._buf = np.concatenate([self._buf, tr.gauges.astype(np.float32)])
            nb = self._buf.shape[0] // BLOCK_SAMPLES
            for b in range(nb):
                blk = self._buf[b * BLOCK_SAMPLES:(b + 1) * BLOCK_SAMPLES]
                first = self._buf_start + b * BLOCK_SAMPLES
                msg = self.T["/s2l/bending/raw"](
                    header=H(S(first), GAUGE_FRAME_ID), channel_names=self.channels,
                    sample_rate_hz=float(self.rate), first_sample_index=int(first),
                    num_samples=BLOCK_SAMPLES, data=blk.reshape(-1), unit="V")
                add(S(first + BLOCK_SAMPLES), "/s2l/bending/raw", msg)
            self._buf = self._buf[nb * BLOCK_SAMPLES:]
            self._buf_start += nb * BLOCK_SAMPLES
        # camera
        if tr.markers_xy is not None:
            for j in range(len(tr.frame_index)):
                st = S(tr.start_sample + int(tr.frame_step[j]))
                msg = self.T["/s2l/camera/markers"](
                    header=H(st, CAMERA_FRAME_ID), frame_index=int(tr.frame_index[j]),
                    marker_ids=self.marker_ids, xy=tr.markers_xy[j].astype(np.float32),
                    visible=tr.markers_visible[j].astype(bool))
                add(st, "/s2l/camera/markers", msg)
        # servo state (global 50 Hz grid)
        k0 = (-tr.start_sample) % self.servo_every
        names = ["shake", "bend_left", "bend_right", "gripper"]
        JS = self.T["/s2l/servo/state"]
        empty = np.zeros(0, np.float64)
        for k in range(k0, tr.nstep, self.servo_every):
            st = S(tr.start_sample + k)
            add(st, "/s2l/servo/state", JS(header=H(st, ""), name=names,
                                             position=tr.servo[k].astype(np.float64),
                                             velocity=empty, effort=empty))
        # truth (global 10 Hz grid)
        k0 = (-tr.start_sample) % self.truth_every
        ST = self.T["/s2l/sim/truth"]
        for k in range(k0, tr.nstep, self.truth_every):
            st = S(tr.start_sample + k)
            c = tr.com[k]
            add(st, "/s2l/sim/truth", ST(
                header=H(st, "world"), container=container,
                payload_mass_g=float(tr.spec.payload_mass_g), label=tr.spec.label,
                com_world=self.Point(x=float(c[0]), y=float(c[1]), z=float(c[2])),
                tilt_deg=float(tr.tilt_deg[k]),
                grasp_cell=float(tr.grasp_cell) if container == "bar" else float("nan")))
        # events
        tid = trial_id(p, tr.index)
        TE = self.T["/s2l/trial/events"]
        for kind, step in (("SHAKE_START", tr.shake_start_step), ("SHAKE_END", tr.shake_end_step),
                           ("WINDOW_END", tr.window_end_step)):
            st = S(tr.start_sample + step)
            add(st, "/s2l/trial/events", TE(
                header=H(st, ""), trial_id=tid, kind=TRIAL_EVENT_KINDS[kind],
                container=container, payload_mass_g=float(tr.spec.payload_mass_g),
                label=tr.spec.label, detail=""))
        out.sort(key=lambda x: (x[0], x[1]))
        for t_ns, _, topic, msg in out:
            self.w.write(topic, msg, t_ns)
        self.n_trials += 1


@dataclass
class GenerateResult:
    """What generate_bag wrote: the bag folder, the trials, messages per topic, wall time [s]."""

    path: Path
    n_trials: int
    counts: dict
    seconds: float


def generate_bag(out: str | Path, params: SimParams, specs: Sequence[TrialSpec], seed: int,
                 progress: Callable[[int], None] | None = None, chunk: int = 64,
                 nthread: int | None = None, sensors=("gauges", "markers")) -> GenerateResult:
    """Simulate ``specs`` and write them as one bag at ``out`` (a new folder).

    Also writes ``<out>/sim_params.yaml`` (parameters, seed, the trial table) after the bag
    is closed; rosbag2 readers ignore it.
    """
    import time

    import yaml

    from .batch import BatchSimulator

    check(len(specs) > 0, "no trials to generate")
    containers = {s.container for s in specs}
    check(len(containers) == 1, f"one container per bag, got {sorted(containers)}")
    container = containers.pop()
    out = Path(out)
    t0 = time.perf_counter()
    with BatchSimulator(params, container, nthread=nthread) as sim, bags.BagWriter(out) as w:
        sw = BagStreamWriter(w, params)
        for tr in sim.iter_simulate(specs, seed=seed, chunk=chunk, progress=progress,
                                    sensors=sensors):
            sw.write_trial(tr, container)
        counts = dict(w.counts)
    meta = dataset_meta(params, specs, seed, container)
    (out / "sim_params.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    return GenerateResult(out, len(specs), counts, time.perf_counter() - t0)


def dataset_meta(params: SimParams, specs, seed: int, container: str) -> dict:
    """What a generated bag's ``sim_params.yaml`` holds: seed, the trial table, every parameter."""
    return {
        "generator": "s2l_drivers.sim (s2l-sim generate)",
        "seed": int(seed),
        "container": container,
        "n_trials": len(specs),
        "trials": [{"index": i, "trial_id": trial_id(params, i), "label": s.label,
                    "payload_mass_g": s.payload_mass_g, "grasp_cell": s.grasp_cell,
                    "radius": s.radius} for i, s in enumerate(specs)],
        "params": plain(params.to_dict()),
    }

"""The datasets of ``s2l-paper``: simulated, then either written as bags or kept in memory.

Two sources give the same trials for the same seeds (``tests/paper/test_dataset_sources.py``):

``bags``
    ``s2l_drivers.sim.dataset.generate_bag`` (the code of ``s2l-sim generate``) writes a rosbag2
    MCAP bag and :func:`~.bag_trials.load_trials` cuts it, exactly like recorded data. This is
    the real bag -> trial path; it costs ~5x the simulation (message serialisation).
``memory``
    ``BatchSimulator`` (the same simulator, the same call as ``generate_bag``: one fresh simulator
    per dataset, start sample 0) and the bag rules applied to the simulated arrays directly:
    the window starts at the first sample at or after SHAKE_END (+ delay), has
    ``round_half_up(window_s * fs)`` samples, must end before WINDOW_END; gauges at the
    SensorBlock rate, markers at the rate ``load_trials`` measures from the frame stamps,
    channels, labels and trial ids as ``load_trials`` builds them.

The report uses the bag source for the first seed set(s) and memory for the rest, so it still
exercises the bag path but fits in its time budget.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from s2l_common.contract import reshake_trial_id
from s2l_common.labels import label_value
from s2l_drivers.sim.batch import BatchSimulator
from s2l_drivers.sim.dataset import dataset_meta, dataset_specs, generate_bag, trial_id
from s2l_drivers.sim.params import SimParams
from s2l_inference.core import Trial
from s2l_inference.core.errors import S2LConfigError, WindowError
from s2l_inference.core.trials import WindowSpec
from s2l_inference.offline.bag_streams import frame_rate
from s2l_inference.offline.bag_trials import Extraction, load_trials
from s2l_inference.windows import marker_channel_names

SOURCES = ("bags", "memory")


@dataclass
class Dataset:
    """One simulated dataset of the report: what it holds, its seed, and how it was made."""

    name: str                   # unique in the report: s<seed set>_<dataset key>
    key: str                    # dataset key (seed_sets.DATASET_SLOTS)
    seed_set: int
    arm: str
    container: str
    masses_g: list[float]
    positions: list[str] | None
    trials_per_position: int
    seed: int
    sensors: list[str]
    timing: dict[str, float] = field(default_factory=dict)
    purpose: str = ""
    source: str = "bags"
    shakes: int = 1               # shakes per grasp (> 1: the sequencer's re-shake; memory only)
    session_h: float = 0.0        # the rig's hours of use (SimParams.drift.session_h; 0: fresh)
    path: Path | None = None      # the bag folder (source "bags")
    n_trials: int = 0
    seconds: float = 0.0
    size_mb: float = 0.0

    def describe(self) -> dict[str, Any]:
        """JSON-friendly description (results.json; without the bag's temporary path)."""
        return {k: v for k, v in vars(self).items() if k != "path"}


@dataclass
class _Recording:
    """The in-memory equivalent of one bag: per trial its whole recorded ringdown per stream."""

    params: Any
    trial_ids: list[str]
    specs: list[Any]
    streams: dict[str, list[np.ndarray]]   # sensing -> per trial (samples SHAKE_END..WINDOW_END, C)
    rates: dict[str, float]
    channels: dict[str, tuple]


class Generator:
    """Makes the report's datasets (``make``) and cuts their trials (``load``), from bags or
    from memory; keeps every dataset's description and writes its ``sim_params.yaml`` copy."""

    def __init__(self, workdir: Path, outdir: Path, progress: bool, log=None):
        self.workdir = workdir
        self.outdir = outdir
        self.progress = progress
        self.log = log or (lambda msg: None)
        self.datasets: list[Dataset] = []
        self._memory: dict[str, _Recording] = {}
        (outdir / "datasets").mkdir(parents=True, exist_ok=True)

    # ------------------------------------------------------------------ make
    def params(self, ds: Dataset):
        """The dataset's simulator parameters: the default rig of its arm plus its timing overrides."""
        p = SimParams.default(ds.arm)
        for k, v in ds.timing.items():
            setattr(p.timing, k, v)
        p.drift.session_h = float(ds.session_h)
        return p.validate()

    def make(self, ds: Dataset) -> Dataset:
        """Simulate ``ds`` from its source; its trials are then available to :meth:`load`."""
        if ds.source not in SOURCES:
            raise S2LConfigError(f"dataset {ds.name}: unknown source {ds.source!r}; expected {SOURCES}")
        if ds.shakes > 1 and ds.source != "memory":
            raise S2LConfigError(f"dataset {ds.name}: {ds.shakes} shakes per grasp need the memory source "
                                 "(s2l-sim generate records one shake per grasp)")
        if any(d.name == ds.name for d in self.datasets):
            raise S2LConfigError(f"dataset {ds.name} is made twice; dataset names must be unique")
        p = self.params(ds)
        specs = dataset_specs(p, ds.container, ds.masses_g, ds.positions, ds.trials_per_position,
                              seed=ds.seed)
        bar = None
        if self.progress:
            from tqdm import tqdm
            bar = tqdm(total=len(specs), unit="trial", desc=f"s2l-paper: simulate {ds.name}",
                       file=sys.stderr, leave=False)
        t0 = time.perf_counter()
        try:
            if ds.source == "bags":
                self._make_bag(ds, p, specs, bar)
            else:
                self._make_memory(ds, p, specs, bar)
        finally:
            if bar is not None:
                bar.close()
        ds.n_trials, ds.seconds = len(specs), time.perf_counter() - t0
        self.datasets.append(ds)
        self.log(f"dataset {ds.name}: {ds.n_trials} trials (seed {ds.seed}, {ds.source}) in {ds.seconds:.1f} s")
        return ds

    def _make_bag(self, ds: Dataset, p, specs, bar) -> None:
        ds.path = self.workdir / ds.name
        generate_bag(ds.path, p, specs, seed=ds.seed, sensors=tuple(ds.sensors),
                     progress=bar.update if bar else None)
        ds.size_mb = sum(f.stat().st_size for f in ds.path.rglob("*") if f.is_file()) / 1e6
        shutil.copy(ds.path / "sim_params.yaml", self.outdir / "datasets" / f"{ds.name}.yaml")

    def _make_memory(self, ds: Dataset, p, specs, bar) -> None:
        import yaml

        sensings = [s for s, sensor in (("bending", "gauges"), ("camera", "markers")) if sensor in ds.sensors]
        cuts: list[dict[str, list[np.ndarray]]] = [{s: [] for s in sensings} for _ in range(ds.shakes)]
        frame_steps: list[np.ndarray] = []
        frame_index: list[np.ndarray] = []
        with BatchSimulator(p, ds.container) as sim:
            kw = dict(progress=bar.update if bar else None, sensors=tuple(ds.sensors))
            grasps = (sim.iter_reshake(specs, seed=ds.seed, shakes=ds.shakes, **kw) if ds.shakes > 1 else
                      ([tr] for tr in sim.iter_simulate(specs, seed=ds.seed, **kw)))
            for shakes in grasps:
                for k, tr in enumerate(shakes):
                    for s in sensings:
                        cuts[k][s].append(_ringdown(tr, s))
                    if "camera" in sensings:
                        frame_steps.append(tr.start_sample + tr.frame_step)
                        frame_index.append(tr.frame_index)
        rates, channels = {}, {}
        if "bending" in sensings:
            _check_gauge_clock(p)
            rates["bending"] = float(p.gauges.rate_hz)
            channels["bending"] = tuple(p.gauge_channel_names())
        if "camera" in sensings:
            dt_ns = int(round(p.timing.timestep * 1e9))
            stamps = np.concatenate(frame_steps).astype(np.int64) * dt_ns + int(p.epoch_ns)
            rates["camera"] = frame_rate(stamps, np.concatenate(frame_index).astype(np.int64), Path(ds.name))
            channels["camera"] = tuple(marker_channel_names(p.marker_ids()))
        for k in range(ds.shakes):
            ids = [reshake_trial_id(trial_id(p, i), k) for i in range(len(specs))]
            self._memory[_shake_key(ds.name, k)] = _Recording(p, ids, list(specs), cuts[k], rates, channels)
        meta = dataset_meta(p, specs, ds.seed, ds.container)
        if ds.shakes > 1:
            meta["shakes_per_grasp"] = ds.shakes
        (self.outdir / "datasets" / f"{ds.name}.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))

    # ------------------------------------------------------------------ load
    def load(self, datasets: Sequence[Dataset], sensing: str, window_s: float | None,
             shake: int = 0) -> Extraction:
        """The trials of ``datasets`` (in order) cut like :func:`load_trials` does: a ``window_s``
        window from SHAKE_END, or (``None``) the whole recorded ringdown; ``shake`` k > 0: the
        k-th re-shake of each grasp (datasets made with ``shakes > k``)."""
        for d in datasets:
            if not 0 <= shake < d.shakes:
                raise S2LConfigError(f"dataset {d.name} has {d.shakes} shake(s) per grasp; shake {shake} "
                                     f"must be 0..{d.shakes - 1}")
        sources = {d.source for d in datasets}
        if len(sources) != 1:
            raise S2LConfigError(f"datasets {[d.name for d in datasets]} mix sources {sorted(sources)}; "
                                 "load bag and memory datasets separately")
        if sources == {"bags"}:
            return load_trials([d.path for d in datasets], sensing, window_s)
        return memory_trials([self._memory[_shake_key(d.name, shake)] for d in datasets],
                             [d.name for d in datasets], sensing, window_s)

    def take(self, ds: Dataset, sensings: Sequence[str], window_s: float | None = 3.0) -> list[dict[str, Extraction]]:
        """Make ``ds``, cut its trials per sensing and per shake, and free it: the one-dataset path.

        Args:
            ds: the dataset (not yet made).
            sensings: the streams to cut (e.g. ``["bending"]``, or both for fused sensing).
            window_s: the window from SHAKE_END (None: the whole recorded ringdown).

        Returns:
            One ``{sensing: Extraction}`` per shake of its grasps (one for ``ds.shakes`` = 1).
        """
        self.make(ds)
        try:
            return [{s: self.load([ds], s, window_s, shake=k) for s in sensings} for k in range(ds.shakes)]
        finally:
            self.forget([ds])

    def forget(self, datasets: Sequence[Dataset]) -> None:
        """Free the in-memory trials of ``datasets`` (the report keeps only its numbers)."""
        for d in datasets:
            for k in range(d.shakes):
                self._memory.pop(_shake_key(d.name, k), None)


def _shake_key(name: str, shake: int) -> str:
    """The in-memory recording of one shake of a dataset's grasps."""
    return name if shake == 0 else f"{name}/shake{shake + 1}"


# ------------------------------------------------------------------------ the bag rules in memory


def _check_gauge_clock(p) -> None:
    """The bag writer emits one gauge sample per physics step, stamped on the physics clock; the
    in-memory cut relies on the same (sample k at k * timestep)."""
    if not np.isclose(p.gauges.rate_hz * p.timing.timestep, 1.0, rtol=0, atol=1e-12):
        raise S2LConfigError(
            f"gauge rate {p.gauges.rate_hz:g} Hz is not one sample per physics step "
            f"({p.timing.timestep:g} s); the in-memory source assumes it - use bags (--bag-sets)")


def _ringdown(tr, sensing: str) -> np.ndarray:
    """Samples of one stream from SHAKE_END up to (not including) WINDOW_END, as float32 like
    the bag's messages. Gauge sample k is stamped at step k; a frame at its exposure step."""
    if sensing == "bending":
        return np.ascontiguousarray(tr.gauges[tr.shake_end_step:tr.window_end_step], dtype=np.float32)
    sel = (tr.frame_step >= tr.shake_end_step) & (tr.frame_step < tr.window_end_step)
    xy = tr.markers_xy[sel].astype(np.float32)
    vis = np.repeat(tr.markers_visible[sel], 2, axis=1)
    return np.where(vis, xy, np.float32("nan"))


def memory_trials(recordings: Sequence[_Recording], names: Sequence[str], sensing: str,
                  window_s: float | None) -> Extraction:
    """Trials of in-memory recordings, as :func:`load_trials` would cut their bags (same window
    rule, channels, rates, labels; trial ids shared by several recordings qualified with the
    recording's name, like a bag's folder name)."""
    if sensing not in ("bending", "camera"):
        raise S2LConfigError(f"the in-memory source has sensing bending or camera, got {sensing!r}")
    window = None if window_s is None else WindowSpec(float(window_s), 0.0)
    seen: dict[str, int] = {}
    for r in recordings:
        for t in r.trial_ids:
            seen[t] = seen.get(t, 0) + 1
    trials: list[Trial] = []
    records: list[dict[str, Any]] = []
    for rec, name in zip(recordings, names):
        if sensing not in rec.streams:
            raise S2LConfigError(f"dataset {name} has no {sensing} stream; simulate its sensor")
        fs, chans = rec.rates[sensing], rec.channels[sensing]
        for tid0, spec, x in zip(rec.trial_ids, rec.specs, rec.streams[sensing]):
            tid = f"{name}:{tid0}" if seen[tid0] > 1 else tid0
            n = x.shape[0] if window is None else window.n_frames(fs)
            if n > x.shape[0]:
                raise WindowError(f"trial {tid} of dataset {name}: the {window_s:g} s window needs {n} "
                                  f"samples at {fs:g} Hz, only {x.shape[0]} were recorded")
            label = label_value(spec.label)
            mass = float(spec.payload_mass_g)
            trials.append(Trial(x[:n], fs, chans, trial_id=tid, sensing=sensing, container=spec.container,
                                payload_mass_g=mass, label=label, shake_end_s=0.0, window=window,
                                meta={"dataset": name, "source": "memory", "bag_trial_id": tid0}))
            records.append({"trial_id": tid, "bag": f"memory:{name}", "label": label,
                            "container": spec.container, "payload_mass_g": mass,
                            "label_source": "events", "n_frames": [int(n)]})
    return Extraction(trials, records, [], [], sensing, window, 0.0)


__all__ = ["Dataset", "Generator", "memory_trials", "SOURCES"]

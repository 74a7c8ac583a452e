"""Calibration of the simulated rig against the paper.

Task I (``python -m s2l_drivers.sim.calibrate``, also ``s2l-sim calibrate``)
    The paper's protocol on simulated trials: cross container, payload at coor1..coor4 (outer
    tips), balanced leave-one-trial-per-group validation with the linear readout of
    ``s2l_inference.core`` (nearest-target decoding over c1..c4):

    * bending gauges: 4-module arm, 12 gauges at 1 kHz, 20 trials per class (80), 3 s window;
    * camera: 3-module arm, 19 markers (38 coordinates) at 30 Hz, 12 trials per class (48).

    Payloads 100, 40 and 20 g. The table prints the paper's counts next to the simulated ones,
    for the raw readout (the paper's Task I) and the dynamic summary.

Task III tilt (``tune_tilt``)
    The grasp pitch stiffness and the bar's own mass that make the demo tilt 43.15 deg after the
    first grasp (60 g at o=+4, grasp at the bar's centre) and 21.51 deg after the regrasp by
    ``params.regrasp_cells`` toward the payload (o=+2).

Joint calibration (``s2l-sim calibrate --fit``)
    Every result of the paper at once (:mod:`s2l_tasks.paper.targets`): a few physical and variability
    parameters (:data:`FIT_PARAMETERS`) are fitted with scipy's Nelder-Mead against the whole
    target table, each candidate measured as the mean over *tuning* seed sets (dataset seeds
    >= 900000, never used by ``make paper``), with the Task III tilt re-tuned for each candidate.
    Every candidate tried is appended to a JSON-lines record; a second run with the same record
    replays it (deterministic) and goes on where the first stopped. The result is written as the
    calibrated default parameter file (``config/sim_calibrated.yaml``, read by
    ``SimParams.default``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from s2l_common.labels import BAR_LABELS, CROSS_LABELS
from s2l_drivers.sim.batch import BatchSimulator
from s2l_drivers.sim.params import SimParamError, SimParams, TrialSpec

from .targets import (
    PAPER_TASK1,
    PAPER_TILT as TILT_TARGETS,
    TASK2_CANDIDATES,
    TUNING_SEED_MIN as TUNING_SEED_BASE,  # tuning dataset seeds are >= this
)

PER_CLASS = {"bending": 20, "camera": 12}


def _readout_api():
    try:
        from s2l_inference.core import balanced_loo
    except ImportError as exc:  # pragma: no cover - depends on the workspace layout
        raise SystemExit(
            "calibration needs the readout core (s2l_inference.core); put "
            "ros2_ws/src/s2l_inference on PYTHONPATH") from exc
    return balanced_loo


def task1_trials(sensing: str, mass_g: float, seed: int, params: SimParams | None = None,
                 per_class: int | None = None, sim: BatchSimulator | None = None):
    """(windows, labels): the readout windows of a simulated Task I dataset."""
    p = params or SimParams.default(sensing)
    n = per_class or PER_CLASS[sensing]
    specs = [TrialSpec.make("cross", mass_g, lab, params=p) for _ in range(n) for lab in CROSS_LABELS]
    own = sim is None
    sim = sim or BatchSimulator(p, "cross")
    try:
        X = [t.data for t in _trials(sim, specs, seed, sensing)]
    finally:
        if own:
            sim.close()
    return X, [s.label for s in specs]


def task1(sensing: str, mass_g: float, seed: int, params: SimParams | None = None,
          representations=("raw", "summary"), per_class: int | None = None, sim=None) -> dict:
    """{representation: (correct, total)} of the balanced LOO on one simulated dataset."""
    balanced_loo = _readout_api()
    X, y = task1_trials(sensing, mass_g, seed, params, per_class, sim)
    out = {}
    for rep in representations:
        res = balanced_loo(X, y, "cross", representation=rep)
        out[rep] = (int(res.correct), int(res.total))
    return out


def calibration_table(seeds=(900001, 900002, 900003, 900004, 900005), masses=(100, 40, 20), params_by_sensing=None,
                      file=sys.stdout) -> list[dict]:
    """Print paper vs simulation; the simulated counts are the mean over ``seeds`` datasets."""
    rows = []
    print("Task I, balanced LOO, cross container (coor1..coor4 at the outer tips), "
          f"dataset seeds {list(seeds)}", file=file)
    print("| sensing | payload | paper | sim raw (mean) | diff | sim raw per seed | sim summary (mean) |", file=file)
    print("|---|---|---|---|---|---|---|", file=file)
    for sensing in ("bending", "camera"):
        p = (params_by_sensing or {}).get(sensing) or SimParams.default(sensing)
        with BatchSimulator(p, "cross") as sim:
            for m in masses:
                raw, summ = [], []
                for sd in seeds:
                    r = task1(sensing, m, sd, p, sim=sim)
                    raw.append(r["raw"][0])
                    summ.append(r["summary"][0])
                    total = r["raw"][1]
                pc, pt = PAPER_TASK1[sensing][m]
                mr = float(np.mean(raw))
                diff = 100.0 * (mr / total - pc / pt)
                rows.append({"sensing": sensing, "mass_g": m, "paper": (pc, pt), "raw": raw,
                             "summary": summ, "total": total, "diff_pp": diff})
                print(f"| {sensing} | {m} g | {pc}/{pt} | {mr:.1f}/{total} | {diff:+.1f} pp | "
                      f"{' '.join(str(x) for x in raw)} | {np.mean(summ):.1f}/{total} |", file=file)
                file.flush()
    ok = all(abs(r["diff_pp"]) <= 10.0 for r in rows)
    print(f"\nwithin +-10 percentage points of the paper (raw readout, mean over seeds): "
          f"{'yes' if ok else 'NO'}", file=file)
    return rows


def tune_tilt(params: SimParams | None = None) -> tuple[float, float, tuple[float, float]]:
    """(grasp_pitch_stiffness, bar_mass, (tilt first, tilt regrasp)) for the Task III demo."""
    from scipy.optimize import brentq

    from s2l_drivers.sim.model import RigModel
    from s2l_drivers.sim.physics import static_tilt_deg

    base = (params or SimParams.default("bending")).copy()
    shift = base.regrasp_cells

    def tilts(k, bm):
        p = base.copy()
        p.arm.grasp_pitch_stiffness = k
        p.container.bar_mass = bm
        rig = RigModel(p, "bar")
        a = static_tilt_deg(rig, TrialSpec.make("bar", 60, "+4", grasp_cell=0.0, params=p))
        b = static_tilt_deg(rig, TrialSpec.make("bar", 60, f"{4 - shift:+g}", grasp_cell=shift, params=p))
        return a, b

    def k_for(bm):
        return brentq(lambda k: tilts(k, bm)[0] - TILT_TARGETS[0], 0.005, 0.5, xtol=1e-9)

    bm = brentq(lambda bm: tilts(k_for(bm), bm)[1] - TILT_TARGETS[1], 0.002, 0.05, xtol=1e-8)
    k = k_for(bm)
    return k, bm, tilts(k, bm)


# --------------------------------------------------------------------------------------------
# The whole target table on simulated trials (no bags: the same windows the bag path cuts)
# --------------------------------------------------------------------------------------------
FIG6B_WINDOWS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0)
BAR_MASS_G = 60.0


def tuning_seed(seed_set: int, k: int) -> int:
    """Dataset seed of dataset ``k`` of tuning seed set ``seed_set`` (>= TUNING_SEED_BASE)."""
    return TUNING_SEED_BASE + 100 * int(seed_set) + int(k)


def _trials(sim: BatchSimulator, specs, seed: int, sensing: str = "bending", full: bool = False):
    """Readout-core Trials of simulated trials: the 3 s window from SHAKE_END (``full``: the whole
    ringdown from SHAKE_END, for window sweeps), labelled."""
    from s2l_inference.core import Trial
    which = ("gauges",) if sensing == "bending" else ("markers",)
    out = []
    for i, t in enumerate(sim.simulate(specs, seed=seed, sensors=which)):
        if sensing == "bending":
            d = t.gauges[t.shake_end_step:] if full else t.window_gauges()
            fs = 1.0 / sim.params.timing.timestep
        else:
            d = t.window_markers()
            fs = sim.params.camera.rate_hz
        out.append(Trial(np.asarray(d, np.float64), fs, trial_id=f"{seed}-{i}", label=specs[i].label))
    return out


def task1_metrics(sims: dict, seed_set: int, masses=(100, 40, 20),
                  seed_of: Callable[[int, int], int] = tuning_seed) -> dict:
    """Task I raw balanced LOO accuracy and the spectral Fisher area A_m per sensing and mass.

    ``seed_of(seed_set, k)`` is the seed of dataset k (default: the tuning seeds).
    """
    from s2l_inference.core import balanced_loo, spectral_fisher_ratio
    out = {}
    for sensing, sim in sims.items():
        p = sim.params
        for k, m in enumerate(masses):
            specs = [TrialSpec.make("cross", m, lab, params=p) for _ in range(PER_CLASS[sensing])
                     for lab in CROSS_LABELS]
            tr = _trials(sim, specs, seed_of(seed_set, k + (10 if sensing == "camera" else 0)), sensing)
            res = balanced_loo(tr, None, "cross", representation="raw")
            out[f"t1_{sensing}_{m:g}"] = res.correct / res.total
            fr = spectral_fisher_ratio(tr, [s.label for s in specs], tr[0].sample_rate)
            out[f"A_{sensing}_{m:g}"] = fr.area(0.0, 15.0)
    return out


def bar_metrics(sim: BatchSimulator, seed_set: int, seed_of: Callable[[int, int], int] = tuning_seed) -> dict:
    """Task II (+-2, +-3 LOO, interpolation), Task III (+4 from +-3) and Fig. 6A/6B on the bar
    (``seed_of`` as in :func:`task1_metrics`)."""
    from s2l_inference.core import leave_one_out, train_test_by_label, window_sweep
    p = sim.params

    def specs(labels, n):
        return [TrialSpec.make("bar", BAR_MASS_G, lab, params=p) for _ in range(n) for lab in labels]

    def seed(k):
        return seed_of(seed_set, 50 + k)

    out = {}
    t2, t3 = _trials(sim, specs(["-2", "+2"], 6), seed(0)), _trials(sim, specs(["-3", "+3"], 6), seed(1))
    for key, tr in (("pm2", t2), ("pm3", t3)):
        for rep in ("raw", "summary"):
            out[f"t2_{key}_{rep}"] = leave_one_out(tr, None, "bar", representation=rep,
                                                   candidates=TASK2_CANDIDATES).correct
    for rep in ("raw", "summary"):
        out[f"t2_interp_{rep}"] = train_test_by_label(t3 + t2, None, "bar", ["-3", "+3"], TASK2_CANDIDATES,
                                                      representation=rep, candidates=TASK2_CANDIDATES).correct
    tr3 = _trials(sim, specs(["-3", "+3"], 14), seed(2))
    te3 = _trials(sim, specs(["+4"], 10), seed(3))
    res = train_test_by_label(tr3 + te3, None, "bar", ["-3", "+3"], ["+4"], representation="summary",
                              candidates=list(BAR_LABELS))
    yb = res.outputs[:, 0]
    out.update(t3_ybar=float(yb.mean()), t3_heavy=int((yb > 2.5).sum()),
               t3_exact=int(sum(x == "+4" for x in res.predicted)))
    tr6, te6 = _trials(sim, specs(["-3", "-1", "+1", "+3"], 6), seed(4)), _trials(sim, specs(["-2", "+2"], 8), seed(5))
    res = train_test_by_label(tr6 + te6, None, "bar", ["-3", "-1", "+1", "+3"], ["-2", "+2"], representation="summary")
    out["f6a_exact"] = res.exact_cell_accuracy(cells=range(-3, 4)).accuracy
    out["f6a_sigma"] = max(r.std for r in res.regression().values())
    p6 = p.copy()
    p6.timing.ringdown_s = p6.timing.window_s = max(FIG6B_WINDOWS)
    with BatchSimulator(p6, "bar", nthread=sim.nthread) as s6:
        full = _trials(s6, specs(TASK2_CANDIDATES, 10), seed(6), full=True)
    rows = window_sweep(full, None, "bar", FIG6B_WINDOWS, protocol=leave_one_out, representation="summary",
                        candidates=TASK2_CANDIDATES)
    out["f6b_windows"] = list(FIG6B_WINDOWS)
    out["f6b_acc"] = [r.correct / r.total for r in rows]
    return out


def static_tilts(p: SimParams) -> tuple[float, float]:
    """Static tilt [deg] with 60 g at o = +4 (grasp at the centre) and after the regrasp."""
    from s2l_drivers.sim.model import RigModel
    from s2l_drivers.sim.physics import static_tilt_deg
    rig = RigModel(p, "bar")
    s = p.regrasp_cells
    return (static_tilt_deg(rig, TrialSpec.make("bar", BAR_MASS_G, "+4", params=p)),
            static_tilt_deg(rig, TrialSpec.make("bar", BAR_MASS_G, f"{4 - s:+g}", grasp_cell=s, params=p)))


def table_metrics(p_bending: SimParams, p_camera: SimParams, seed_sets: Sequence[int],
                  progress: Callable[[str], None] | None = None,
                  seed_of: Callable[[int, int], int] = tuning_seed) -> list[dict]:
    """The metrics of :mod:`s2l_tasks.paper.targets` for each seed set.

    Args:
        p_bending: the bending rig's parameters (Task I bending and the bar).
        p_camera: the camera rig's parameters (Task I camera).
        seed_sets: the seed sets, one metrics dict each.
        progress: called with a line after each seed set.
        seed_of: ``seed_of(seed_set, k)`` = the seed of the set's dataset k (k < 100); the default
            gives the tuning seeds, ``seed_sets.robustness_seed`` evaluation seeds.

    Returns:
        One metrics dict per seed set, in order.
    """
    t1, t2 = static_tilts(p_bending)
    rows = []
    with BatchSimulator(p_bending, "cross") as sb, BatchSimulator(p_camera, "cross") as sc, \
            BatchSimulator(p_bending, "bar") as sbar:
        for s in seed_sets:
            m = {"tilt_first": t1, "tilt_second": t2}
            m.update(task1_metrics({"bending": sb, "camera": sc}, s, seed_of=seed_of))
            m.update(bar_metrics(sbar, s, seed_of=seed_of))
            rows.append(m)
            if progress:
                progress(f"seed set {s} done")
    return rows


# --------------------------------------------------------------------------------------------
# Joint calibration
# --------------------------------------------------------------------------------------------
#: (dotted parameter, lower, upper): what the joint calibration fits. Everything else keeps its
#: documented value. Each is physical (docs/simulation.md says why):
FIT_PARAMETERS = (
    ("variability.gauge_offset_v", 0.03, 0.6),              # per-trial bridge offset [V]
    ("variability.cross_grasp_position_jitter", 0.001, 0.015),  # grasp scatter on the cross [m]
    ("arm.creep_fraction", 0.3, 6.0),                       # delayed / instantaneous crease compliance
    ("arm.creep_tau_s", 0.8, 30.0),                         # crease retardation time [s]
    ("variability.residual_angle_rad", 0.0005, 0.004),      # sway left by grasp + lift [rad] (rate 10x per s)
    ("variability.gauge_drift_v_per_s", 0.0003, 0.004),     # bridge drift during a trial [V/s]
    ("arm.drag_rate", 0.05, 0.4),                           # viscous medium: the ringdown's time scale
    ("variability.grasp_position_jitter", 0.0003, 0.003),   # grasp scatter on the bar's adapters [m]
    ("variability.container_yaw_jitter_deg", 0.5, 6.0),     # yaw of the container in the fingers [deg]
    ("variability.camera_shift_px", 0.1, 2.0),              # per-trial image shift (tripod, tracker) [px]
    ("variability.camera_outlier_px", 1.0, 20.0),           # a bad camera trial's extra shift [px]
    ("variability.load_age_jitter_s", 0.01, 0.2),           # grasp-to-shake time scatter of the primitives [s]
    ("variability.gauge_gain_rel", 0.001, 0.02),            # per-trial bridge gain change (temperature) [-]
    ("variability.impulse_amplitude_rel", 0.01, 0.2),       # shake servo's throw, trial to trial [-]
    ("variability.camera_marker_offset_px", 0.02, 0.5),     # per-trial centroid bias of each marker [px]
)
CALIBRATED_FILE = "config/sim_calibrated.yaml"
FAILED_LOSS = 1.0e6   #: the loss of a candidate the simulator cannot run (recorded with the reason)


def _set(p: SimParams, dotted: str, value: float) -> None:
    sec, name = dotted.split(".")
    setattr(getattr(p, sec), name, float(value))
    if dotted == "variability.residual_angle_rad":  # the sway's rate: the same sway at ~1.6 Hz
        p.variability.residual_rate_rad_s = 10.0 * float(value)


def _get(p: SimParams, dotted: str) -> float:
    sec, name = dotted.split(".")
    return float(getattr(getattr(p, sec), name))


def candidate(values: Sequence[float], base: dict | None = None) -> tuple[SimParams, SimParams]:
    """(bending, camera) parameter sets with the fitted values and the Task III tilt re-tuned."""
    out = []
    for arm in ("bending", "camera"):
        p = SimParams.default(arm, calibrated=False) if base is None else SimParams.from_dict(base[arm])
        for (name, _lo, _hi), v in zip(FIT_PARAMETERS, values):
            _set(p, name, v)
        out.append(p)
    k, bm, _ = tune_tilt(out[0])
    for p in out:
        p.arm.grasp_pitch_stiffness, p.container.bar_mass = float(k), float(bm)
    return out[0], out[1]


def rig_fingerprint() -> str:
    """Hash of what a candidate's result depends on besides its fitted values: the MJCF the rig
    compiles to (model structure, servo and integrator settings) and every parameter, for both
    arms and both containers, from the dataclass defaults the candidates start from."""
    import hashlib
    import json

    from s2l_drivers.sim.model import build_mjcf
    h = hashlib.sha256()
    for arm in ("bending", "camera"):
        p = SimParams.default(arm, calibrated=False)
        h.update(json.dumps(p.to_dict(), sort_keys=True, default=str).encode())
        for container in ("bar", "cross"):
            h.update(build_mjcf(p, container).encode())
    return h.hexdigest()[:16]


class CalibrationRecord:
    """Append-only JSON-lines record of every candidate tried (resumable: a candidate already in
    the record is not simulated again). Rows measured on another rig (rig_fingerprint) are kept
    in the file but never replayed."""

    def __init__(self, path):
        import json
        self.path = Path(path)
        self.rig = rig_fingerprint()
        self.rows: dict = {}
        self.stale = 0
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                if line.strip():
                    r = json.loads(line)
                    if r.get("rig") != self.rig:
                        self.stale += 1
                        continue
                    self.rows[self.key(r["values"])] = r

    @staticmethod
    def key(values: Sequence[float]) -> str:
        return ",".join(f"{float(v):.6g}" for v in values)

    def get(self, values):
        return self.rows.get(self.key(values))

    def add(self, row: dict) -> None:
        import json
        row = {**row, "rig": self.rig}
        self.rows[self.key(row["values"])] = row
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as f:
            f.write(json.dumps(row) + "\n")


def evaluate_candidate(values, seed_sets, record: CalibrationRecord | None = None) -> dict:
    """Loss and mean metrics of one candidate (from the record if it was tried before)."""
    from .targets import mean_metrics, total_loss
    if record is not None and (hit := record.get(values)) is not None and hit["seed_sets"] == list(seed_sets):
        return hit
    names = [n for n, _, _ in FIT_PARAMETERS]
    try:
        pb, pc = candidate(values)
        per_seed = table_metrics(pb, pc, seed_sets)
    except (RuntimeError, ValueError) as exc:   # e.g. no static equilibrium: a rig that cannot hold the bar
        row = {"values": [float(v) for v in values], "names": names, "seed_sets": list(seed_sets),
               "loss": FAILED_LOSS, "error": str(exc)}
    else:
        mean = {k: (v.tolist() if isinstance(v, np.ndarray) else float(v))
                for k, v in mean_metrics(per_seed).items()}
        row = {"values": [float(v) for v in values], "names": names, "seed_sets": list(seed_sets),
               "loss": total_loss(mean), "mean": mean,
               "grasp_pitch_stiffness": pb.arm.grasp_pitch_stiffness, "bar_mass": pb.container.bar_mass}
    if record is not None:
        record.add(row)
    return row


def fit(start: Sequence[float], seed_sets: Sequence[int], budget: int, record_path,
        file=sys.stderr, only: Sequence[str] | None = None) -> dict:
    """Nelder-Mead (scipy.optimize) over FIT_PARAMETERS, scaled to [0, 1] within their bounds.

    Args:
        start: one value per FIT_PARAMETERS entry (the simplex's first vertex).
        seed_sets: tuning seed sets every candidate is measured on.
        budget: candidates to try at most (replays from the record count too).
        record_path: the JSON-lines record (resumed from, appended to).
        file: where the progress bar goes.
        only: fit just these parameters (names from FIT_PARAMETERS); the others stay at ``start``.
            Every recorded candidate still carries the whole parameter vector.

    Returns:
        The record row of the best candidate (values, loss, mean metrics).

    Raises:
        ValueError: a name in ``only`` is not a fitted parameter.
    """
    from scipy.optimize import minimize
    from tqdm import tqdm

    names = [n for n, _, _ in FIT_PARAMETERS]
    unknown = sorted(set(only or ()) - set(names))
    if unknown:
        raise ValueError(f"{unknown} not fitted; choose from {names}")
    free = np.array([i for i, n in enumerate(names) if not only or n in only])
    lo = np.array([b[1] for b in FIT_PARAMETERS])
    hi = np.array([b[2] for b in FIT_PARAMETERS])
    x0 = np.asarray(start, float)
    record = CalibrationRecord(record_path)
    if record.stale:
        print(f"{record.path}: {record.stale} candidate(s) measured on another rig (other physics or "
              "defaults) are not replayed", file=file)
    best: dict = {}
    bar = tqdm(total=budget, desc="s2l-sim calibrate", unit="candidate", file=file)

    def objective(u):
        x = x0.copy()
        x[free] = lo[free] + np.clip(u, 0.0, 1.0) * (hi[free] - lo[free])
        row = evaluate_candidate(x, seed_sets, record)
        if not best or row["loss"] < best["loss"]:
            best.clear()
            best.update(row)
        bar.update(1)
        bar.set_postfix(loss=f"{row['loss']:.3g}", best=f"{best['loss']:.3g}")
        return row["loss"] + float(np.sum(np.clip(u - 1, 0, None) ** 2 + np.clip(-u, 0, None) ** 2))

    u0 = (x0[free] - lo[free]) / (hi[free] - lo[free])
    simplex = [u0] + [u0 + np.eye(len(u0))[i] * (0.18 if u0[i] < 0.8 else -0.18) for i in range(len(u0))]
    minimize(objective, u0, method="Nelder-Mead",
             options={"maxfev": budget, "initial_simplex": np.array(simplex), "xatol": 0.02, "fatol": 0.05})
    bar.close()
    return best


def write_calibrated(row: dict, path, command: str) -> None:
    """The calibrated default parameter file: the fitted values and the re-tuned tilt parameters."""
    import datetime

    import yaml
    d: dict = {}
    for name, v in zip(row["names"], row["values"]):
        sec, field_ = name.split(".")
        d.setdefault(sec, {})[field_] = float(f"{v:.6g}")
        if name == "variability.residual_angle_rad":
            d[sec]["residual_rate_rad_s"] = float(f"{10 * v:.6g}")
    d.setdefault("arm", {})["grasp_pitch_stiffness"] = float(f"{row['grasp_pitch_stiffness']:.6g}")
    d.setdefault("container", {})["bar_mass"] = float(f"{row['bar_mass']:.6g}")
    header = (f"# Calibrated defaults of the simulated rig, written by\n#   {command}\n"
              f"# on {datetime.date.today().isoformat()}: joint fit against the paper's target table\n"
              f"# (s2l_tasks/paper/targets.py) on tuning seed sets {row['seed_sets']} (dataset seeds >= "
              f"{TUNING_SEED_BASE}); loss {row['loss']:.4g}.\n"
              "# SimParams.default() applies these over the dataclass defaults; docs/simulation.md\n"
              "# explains every parameter and why its value is physical.\n")
    Path(path).write_text(header + yaml.safe_dump(d, sort_keys=True))


#: The per-trial variability sources ``--ablate`` switches off one at a time (name: parameters
#: set to 0). The rig build's asymmetries stay: they are the same rig for every trial.
ABLATIONS = {
    "bridge offsets": ("variability.gauge_offset_v", "variability.gauge_common_offset_v"),
    "bridge drift": ("variability.gauge_drift_v_per_s",),
    "bridge gain change": ("variability.gauge_gain_rel",),
    "grasp-to-shake time": ("variability.load_age_jitter_s",),
    "sway at the grasp": ("variability.residual_angle_rad", "variability.residual_rate_rad_s"),
    "container yaw": ("variability.container_yaw_jitter_deg",),
    "grasp point (bar)": ("variability.grasp_position_jitter",),
    "grasp point (cross)": ("variability.cross_grasp_position_jitter",),
    "impulse": ("variability.impulse_amplitude_rel", "variability.impulse_latency_max_s",
                "variability.impulse_duration_jitter_s"),
    "stiffness change": ("variability.trial_stiffness_rel",),
    "camera shift and outliers": ("variability.camera_shift_px", "variability.camera_outlier_px"),
}


def parse_settings(items: Sequence[str]) -> dict[str, float]:
    """``NAME=VALUE`` items (dotted parameter names of :class:`SimParams`) as a dict.

    Raises:
        ValueError: naming the item that is not NAME=NUMBER or not a parameter.
    """
    p = SimParams.default("bending")
    out = {}
    for item in items:
        name, eq, val = item.partition("=")
        sec, _, field = name.partition(".")
        if not eq or not hasattr(getattr(p, sec, None), field or "-"):
            raise ValueError(f"{item!r} is not NAME=VALUE with NAME a parameter such as arm.tendon_slack "
                             "(s2l-sim params lists them)")
        try:
            out[name] = float(val)
        except ValueError:
            raise ValueError(f"{item!r}: {val!r} is not a number") from None
    return out


def with_settings(settings: dict[str, float]) -> tuple[SimParams, SimParams]:
    """(bending, camera) calibrated defaults with ``settings`` applied; the Task III tilt is
    re-tuned when a setting changes the arm or the container (variability cannot move it)."""
    out = []
    for arm in ("bending", "camera"):
        p = SimParams.default(arm)
        for name, v in settings.items():
            _set(p, name, v)
        p.validate()
        out.append(p)
    if any(n.startswith(("arm.", "container.")) for n in settings):
        k, bm, _ = tune_tilt(out[0])
        for p in out:
            p.arm.grasp_pitch_stiffness, p.container.bar_mass = float(k), float(bm)
    return out[0], out[1]


def ablation_table(seed_sets: Sequence[int], settings: dict[str, float] | None = None, file=sys.stdout) -> list[dict]:
    """Which variability source limits which result: the bar's rows and Task I at 20 g with each
    source of :data:`ABLATIONS` off in turn (mean over the tuning seed sets), as a markdown table.

    Returns:
        One dict per variant: ``variant`` and its mean metrics.
    """
    from tqdm import tqdm
    variants = {"calibrated defaults": ()} | ABLATIONS
    rows = []
    print("| switched off | Task I 20 g bending / camera [%] | II +-2 / +-3 summary (raw) | II interp. | "
          "III heavy / +4 / ybar | 6A exact / sigma | 6B 0.5 / 1 / 3 s [%] |", file=file)
    print("|---|---|---|---|---|---|---|", file=file)
    for name, params in tqdm(variants.items(), desc="ablation", unit="variant", file=sys.stderr):
        pb, pc = with_settings({**(settings or {}), **{n: 0.0 for n in params}})
        per = []
        with BatchSimulator(pb, "cross") as sb, BatchSimulator(pc, "cross") as sc, BatchSimulator(pb, "bar") as sbar:
            for s in seed_sets:
                m = task1_metrics({"bending": sb, "camera": sc}, s, masses=(20,))
                m.update(bar_metrics(sbar, s))
                per.append(m)
        m = {k: np.mean([np.asarray(r[k], float) for r in per], axis=0) for k in per[0]}
        f6 = np.asarray(m["f6b_acc"]) * 100
        w = list(FIG6B_WINDOWS)
        print(f"| {'-' if not params else name} | {100 * m['t1_bending_20']:.0f} / {100 * m['t1_camera_20']:.0f} | "
              f"{m['t2_pm2_summary']:.1f} ({m['t2_pm2_raw']:.1f}) / "
              f"{m['t2_pm3_summary']:.1f} ({m['t2_pm3_raw']:.1f}) | "
              f"{m['t2_interp_summary']:.1f} | {m['t3_heavy']:.1f} / {m['t3_exact']:.1f} / {m['t3_ybar']:+.2f} | "
              f"{100 * m['f6a_exact']:.0f} % / {m['f6a_sigma']:.2f} | "
              f"{f6[w.index(0.5)]:.0f} / {f6[w.index(1.0)]:.0f} / {f6[w.index(3.0)]:.0f} |", file=file, flush=True)
        rows.append({"variant": name, **{k: v.tolist() for k, v in m.items()}})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="s2l-sim calibrate",
                                 description="Calibrate the simulated rig against the paper: the Task I "
                                             "table (default), the whole target table (--table) or the "
                                             "joint fit (--fit [--write])")
    ap.add_argument("--seeds", type=int, nargs="+", default=[TUNING_SEED_BASE + k for k in range(1, 6)],
                    help="Task I table: dataset seeds (default: tuning seeds 900001..900005); the "
                         "table shows the mean over them")
    ap.add_argument("--quick", action="store_true", help="Task I table: 100 g and 20 g only")
    ap.add_argument("--tilt", action="store_true", help="also re-derive the Task III tilt parameters")
    ap.add_argument("--table", action="store_true",
                    help="the whole target table (every row of the paper) for the current defaults")
    ap.add_argument("--ablate", action="store_true",
                    help="which variability source limits which result: the bar's rows and Task I at 20 g "
                         "with each per-trial source switched off in turn (tuning seed sets)")
    ap.add_argument("--set", nargs="+", default=[], metavar="NAME=VALUE", dest="settings",
                    help="--table/--ablate: measure the defaults with these parameters changed "
                         "(e.g. arm.torsion_damping=0.001 timing.physics_dt=0.003); nothing is written")
    ap.add_argument("--fit", action="store_true",
                    help="joint fit of FIT_PARAMETERS against the whole target table (scipy Nelder-Mead)")
    ap.add_argument("--seed-sets", type=int, nargs="+", default=[1, 2, 3],
                    help="tuning seed sets for --table/--fit (dataset seeds 900000 + 100 * set + k)")
    ap.add_argument("--budget", type=int, default=40, help="--fit: candidates to try at most")
    ap.add_argument("--record", default="out/calibration/record.jsonl",
                    help="--fit: JSON-lines record of every candidate (resumes from it)")
    ap.add_argument("--only", nargs="+", default=[], metavar="NAME",
                    help="--fit: fit only these of FIT_PARAMETERS, the others held at their start values")
    ap.add_argument("--start", nargs="+", default=[], metavar="NAME=VALUE",
                    help="--fit: start values (e.g. arm.creep_fraction=2.5), default the current defaults")
    ap.add_argument("--write", metavar="YAML", nargs="?", const="", default=None,
                    help="--fit: write the best candidate as the calibrated default parameter file "
                         f"(default: the package's {CALIBRATED_FILE})")
    a = ap.parse_args(argv)
    if a.budget < 1:
        ap.error(f"--budget must be >= 1, got {a.budget}")
    if any(s < 0 for s in a.seed_sets):
        ap.error(f"--seed-sets must be >= 0, got {a.seed_sets}")
    if a.write and Path(a.write).exists():
        ap.error(f"--write {a.write} exists; give a new file (or --write alone for the package's defaults)")
    try:
        settings = parse_settings(a.settings)
    except ValueError as exc:
        ap.error(f"--set: {exc}")
    if a.only and not a.fit:
        ap.error("--only goes with --fit")
    if settings and (a.fit or not (a.table or a.ablate)):
        ap.error("--set goes with --table or --ablate (--fit starts from --start)")
    if a.ablate:
        try:
            with_settings(settings)
        except SimParamError as exc:
            ap.error(f"--set: {exc}")
        try:
            ablation_table(a.seed_sets, settings)
        except SimParamError as exc:   # e.g. a --set rig whose physics diverges
            ap.exit(2, f"s2l-sim calibrate: error: {exc}\n")
        print(f"tuning seed sets {a.seed_sets}; Fig. 6B: the bar's summary LOO accuracy per window")
        return 0
    if a.fit or a.table:
        from .targets import mean_metrics, table, total_loss
        if a.fit:
            p0 = SimParams.default("bending")
            given = {}
            for item in a.start:
                name, _, val = item.partition("=")
                if name not in {n for n, _, _ in FIT_PARAMETERS}:
                    ap.error(f"--start: {name!r} is not fitted; choose from {[n for n, _, _ in FIT_PARAMETERS]}")
                try:
                    given[name] = float(val)
                except ValueError:
                    ap.error(f"--start: {item!r} is not NAME=NUMBER")
            start = [min(max(given.get(n, _get(p0, n)), lo), hi) for n, lo, hi in FIT_PARAMETERS]
            try:
                best = fit(start, a.seed_sets, a.budget, a.record, only=a.only)
            except ValueError as exc:
                ap.error(f"--only: {exc}")
            print("best candidate: " + ", ".join(f"{n}={v:.4g}" for n, v in zip(best["names"], best["values"])))
            print(table(best["mean"]))
            print(f"loss {best['loss']:.4g} (0 = every target met), tuning seed sets {a.seed_sets}")
            if a.write is not None:
                from s2l_drivers.sim.params import calibrated_file
                path = a.write or calibrated_file()
                # the start point made explicit: the defaults it came from are what --write
                # replaces, so the command in the header replays the fit from its record
                args = [x for x in (sys.argv[1:] if argv is None else argv)]
                if "--start" in args:
                    i = args.index("--start") + 1
                    while i < len(args) and not args[i].startswith("--"):
                        del args[i]
                    args.remove("--start")
                args += ["--start"] + [f"{n}={v:.6g}" for (n, _, _), v in zip(FIT_PARAMETERS, start)]
                write_calibrated(best, path, "s2l-sim calibrate " + " ".join(args))
                print(f"wrote {path}")
            return 0
        try:
            pb, pc = with_settings(settings)
        except SimParamError as exc:
            ap.error(f"--set: {exc}")
        try:
            per_seed = table_metrics(pb, pc, a.seed_sets, progress=lambda s: print(f"  {s}", file=sys.stderr))
        except SimParamError as exc:   # e.g. a --set rig whose physics diverges
            ap.exit(2, f"s2l-sim calibrate: error: {exc}\n")
        m = mean_metrics(per_seed)
        print(table(m))
        print(f"loss {total_loss(m):.4g} (0 = every target met), tuning seed sets {a.seed_sets}")
        return 0
    if a.tilt:
        k, bm, (t1, t2) = tune_tilt()
        print(f"Task III tilt: grasp_pitch_stiffness={k:.6f} N*m/rad, bar_mass={bm * 1000:.2f} g "
              f"-> {t1:.2f} deg (o=+4) / {t2:.2f} deg (regrasp)")
    rows = calibration_table(seeds=a.seeds, masses=(100, 20) if a.quick else (100, 40, 20))
    return 0 if all(abs(r["diff_pp"]) <= 10.0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

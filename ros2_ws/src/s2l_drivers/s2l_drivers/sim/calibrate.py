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
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from .batch import BatchSimulator
from .params import CROSS_LABELS, SimParams, TrialSpec

PAPER_TASK1 = {  # sensing -> mass [g] -> (correct, total)
    "bending": {100: (78, 80), 40: (68, 80), 20: (54, 80)},
    "camera": {100: (44, 48), 40: (44, 48), 20: (41, 48)},
}
PER_CLASS = {"bending": 20, "camera": 12}
TILT_TARGETS = (43.15, 21.51)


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
        which = ("gauges",) if sensing == "bending" else ("markers",)
        trials = sim.simulate(specs, seed=seed, sensors=which)
    finally:
        if own:
            sim.close()
    if sensing == "bending":
        X = [t.window_gauges().astype(np.float64) for t in trials]
    else:
        X = [t.window_markers().astype(np.float64) for t in trials]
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


def calibration_table(seeds=(1, 2, 3, 4, 5), masses=(100, 40, 20), params_by_sensing=None,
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

    from .model import RigModel
    from .physics import static_tilt_deg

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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m s2l_drivers.sim.calibrate",
                                 description="Task I calibration of the simulated rig vs the paper")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5],
                    help="dataset seeds; the table shows the mean over them")
    ap.add_argument("--quick", action="store_true", help="100 g and 20 g only")
    ap.add_argument("--tilt", action="store_true", help="also re-derive the Task III tilt parameters")
    a = ap.parse_args(argv)
    if a.tilt:
        k, bm, (t1, t2) = tune_tilt()
        print(f"Task III tilt: grasp_pitch_stiffness={k:.6f} N*m/rad, bar_mass={bm * 1000:.2f} g "
              f"-> {t1:.2f} deg (o=+4) / {t2:.2f} deg (regrasp)")
    rows = calibration_table(seeds=a.seeds, masses=(100, 20) if a.quick else (100, 40, 20))
    return 0 if all(abs(r["diff_pp"]) <= 10.0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

"""The paper's experiments on the simulated rig: one function per experiment, run on one seed set.

Each experiment makes its datasets through a :class:`~.datasets.Generator` (simulated by the
rig's own code, cut as bags or in memory with identical trials), runs the readout core's
protocols and analyses on them and returns plain numbers; nothing is tuned here. The live demo
(Task III) runs the step-wise simulator (``RigSim``); the tilt row uses the static equilibrium of
the rig (``s2l_drivers.sim.physics.static_tilt_deg``). :func:`run_seed_set` runs them all; its
result is one entry of the report's ``sets`` (:mod:`.cli` writes them to ``results.json``).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from s2l_drivers.sim.batch import BatchSimulator
from s2l_drivers.sim.model import RigModel
from s2l_drivers.sim.params import SimParamError, SimParams, TrialSpec
from s2l_drivers.sim.physics import static_tilt_deg
from s2l_drivers.sim.stepper import RigSim
from s2l_inference.core import (
    Readout,
    Trial,
    balanced_loo,
    bar_scheme,
    leave_one_out,
    pls_raw,
    pls_summary,
    spectral_fisher_ratio,
    train_test_by_label,
    window_sweep,
)

from . import beyond, beyond_drift, beyond_fusion
from .datasets import Dataset, Generator
from .seed_sets import SEED_SET_STRIDE, TASK3_SPREAD_PAIRS, dataset_seed, seed_table
from .targets import PAPER, TASK2_CANDIDATES, TASK3_HEAVY_Y

BAR_ALL = ["-4", "-3", "-2", "-1", "0", "+1", "+2", "+3", "+4"]
FISHER_BAND_HZ = (0.0, 15.0)   # up to the camera's Nyquist frequency, the same band for both sensings
BAR_MASS_G = 60.0              # Task III's payload; the paper gives none for Task II / Fig. 6
FIG6B_SUMMARY_CURVE = "bar LOO summary (o = +-2, +-3)"

#: trial counts of a full and a --quick run
CONFIGS = {
    "full": dict(t1_masses=[100.0, 40.0, 20.0], per_class={"bending": 20, "camera": 12}, t2_n=6,
                 t3=(14, 10), f6a=(6, 8), f6b=(10, 20, [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0], 6.0, True),
                 drift_quick=False),
    "quick": dict(t1_masses=[100.0, 20.0], per_class={"bending": 3, "camera": 3}, t2_n=3, t3=(3, 3),
                  f6a=(2, 3), f6b=(3, 0, [1.0, 2.0, 3.0], 3.0, False), drift_quick=True),
}

# Labels come as the bag reader gives them ("-3" is the int -3, "+3" the string): the bar
# scheme's canonical label is the key to compare them by.
_bar_key = bar_scheme().resolve


class RunLog:
    """Stage lines on stderr (progress), kept with their time for the report's run log."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.t0 = time.perf_counter()
        self.lines: list[str] = []

    def __call__(self, msg: str) -> None:
        line = f"[{time.perf_counter() - self.t0:6.1f} s] {msg}"
        self.lines.append(line)
        print(f"s2l-paper: {line}", file=sys.stderr, flush=True)


#: the stage lines of the running report (stderr, and the report's run log)
log = RunLog()


def _dataset(ss: int, key: str, source: str, arm: str, container: str, masses: list[float],
             positions: list[str] | None, n: int, sensors: list[str], purpose: str,
             timing: dict[str, float] | None = None) -> Dataset:
    """A dataset of seed set ``ss``, named ``s<ss>_<key>``, seeded by the seed-set mapping."""
    return Dataset(f"s{ss}_{key}", key, ss, arm, container, masses, positions, n, dataset_seed(ss, key),
                   sensors, dict(timing or {}), purpose, source)


def task1(gen: Generator, ss: int, source: str, masses: Sequence[float],
          per_class: dict[str, int]) -> dict[str, Any]:
    """Cross container, balanced LOO, bending (4-module arm, 12 gauges) and camera (3-module arm,
    19 markers), raw readout as in the paper (summary reported too); confusion and J_m(f) /
    A_m of every dataset."""
    out: dict[str, Any] = {"rows": [], "confusion": {}, "fisher": {}}
    for sensing, arm, sensors in (("bending", "bending", ["gauges"]), ("camera", "camera", ["markers"])):
        for m in masses:
            ds = gen.make(_dataset(ss, f"task1_{sensing}_{m:g}g", source, arm, "cross", [m], None,
                                   per_class[sensing], sensors, f"Task I {sensing} {m:g} g"))
            ex = gen.load([ds], sensing, 3.0)
            r_raw = balanced_loo(ex.trials, None, "cross", representation="raw")
            r_sum = balanced_loo(ex.trials, None, "cross", representation="summary")
            c = r_raw.confusion
            out["confusion"][f"{sensing}_{m:g}"] = {"true": list(c.true_labels), "pred": list(c.pred_labels),
                                                    "matrix": c.matrix.tolist(), "counts": r_raw.counts}
            fs = ex.trials[0].sample_rate
            fr = spectral_fisher_ratio(ex.trials, ex.labels, fs)
            keep = fr.freqs <= (20.0 if sensing == "bending" else fs / 2)
            out["fisher"][f"{sensing}_{m:g}"] = {"freqs": fr.freqs[keep], "J": fr.J[keep],
                                                 "A": fr.area(*FISHER_BAND_HZ), "mass_g": m, "sensing": sensing}
            pc, pt = PAPER["task1"][sensing].get(int(m), (None, None))
            out["rows"].append({"sensing": sensing, "mass_g": m, "paper": [pc, pt], "total": r_raw.total,
                                "raw": r_raw.correct, "summary": r_sum.correct})
            gen.forget([ds])
        log(f"seed set {ss} Task I {sensing}: raw " + ", ".join(
            f"{r['mass_g']:g} g {r['raw']}/{r['total']}" for r in out["rows"] if r["sensing"] == sensing)
            + ", A_m " + " ".join(f"{f['A']:.2f}" for f in out["fisher"].values() if f["sensing"] == sensing))
    return out


def _ybar_rows(res) -> list[dict[str, Any]]:
    return [{"trial_id": t, "label": l, "ybar": float(o[0]), "predicted": p}
            for t, l, o, p in zip(res.trial_ids, res.labels, res.outputs, res.predicted)]


def _sign_correct(res) -> int:
    truth = np.array([res.scheme.vector(l)[0] for l in res.labels])
    return int((np.sign(res.outputs[:, 0]) == np.sign(truth)).sum())


def _protocol_summary(res) -> dict[str, Any]:
    reg = res.regression()
    return {"counts": res.counts, "correct": res.correct, "total": res.total,
            "sign_correct": _sign_correct(res),
            "regression": {l: [r.mean, r.std, r.n] for l, r in reg.items()},
            "rows": _ybar_rows(res)}


def _separation(scores: np.ndarray, y: np.ndarray) -> float:
    """Between-class / within-class scatter (traces) of the 2-D PLS scores: larger = more
    compact, better separated clusters."""
    mu = scores.mean(axis=0)
    sb = sw = 0.0
    for v in np.unique(y):
        s = scores[y == v]
        sb += len(s) * float(((s.mean(axis=0) - mu) ** 2).sum())
        sw += float(((s - s.mean(axis=0)) ** 2).sum())
    return sb / sw if sw > 0 else float("inf")


def task2(gen: Generator, ss: int, source: str, n: int) -> dict[str, Any]:
    """Bar, 60 g: LOO at +-2 and at +-3 (12 trials each), raw vs summary; interpolation (train +-3,
    test +-2 and +-3); PLS of raw vs summary on all 24 trials."""
    out: dict[str, Any] = {}
    ds2 = gen.make(_dataset(ss, "task2_pm2", source, "bending", "bar", [BAR_MASS_G], ["-2", "+2"], n,
                            ["gauges"], "Task II C: o = +-2, LOO"))
    ds3 = gen.make(_dataset(ss, "task2_pm3", source, "bending", "bar", [BAR_MASS_G], ["-3", "+3"], n,
                            ["gauges"], "Task II D/E: o = +-3, LOO; training set of E"))
    for key, ds in (("pm2", ds2), ("pm3", ds3)):
        ex = gen.load([ds], "bending", 3.0)
        for rep in ("raw", "summary"):
            res = leave_one_out(ex.trials, None, "bar", representation=rep, candidates=TASK2_CANDIDATES)
            out[f"{key}_{rep}"] = _protocol_summary(res)
    both = gen.load([ds3, ds2], "bending", 3.0)
    for rep in ("raw", "summary"):
        res = train_test_by_label(both.trials, None, "bar", ["-3", "+3"], TASK2_CANDIDATES,
                                  representation=rep, candidates=TASK2_CANDIDATES)
        out[f"interp_{rep}"] = _protocol_summary(res)
    y = np.array([int(str(l)) for l in both.labels], dtype=float)
    pr, ps = pls_raw(both.trials, y), pls_summary(both.trials, y)
    out["pls"] = {"y": y, "raw": pr.scores, "summary": ps.scores,
                  "separation_raw": _separation(pr.scores, y), "separation_summary": _separation(ps.scores, y),
                  "raw_dims": int(both.trials[0].data.size)}
    gen.forget([ds2, ds3])
    log(f"seed set {ss} Task II: " + ", ".join(f"{k} {v['counts']}" for k, v in out.items() if k != "pls"))
    return out


def bar_signal_diagnosis() -> dict[str, float]:
    """How large the bar's COM cue is in the simulator: the ideal rig's (noise-free, nominal)
    window-mean gauge shift for one cell (+2 -> +3) and for the side (-2 -> +2), against the
    per-trial gauge offset spread of the variability model. A physics diagnostic on the
    BatchSimulator directly (3 nominal trials), not a dataset."""
    p = SimParams.default("bending")
    with BatchSimulator(p, "bar") as sim:
        tr = sim.simulate([TrialSpec.make("bar", BAR_MASS_G, l, params=p) for l in ("-2", "+2", "+3")],
                          seed=0, nominal=True, sensors=("gauges",))
    mu = np.array([t.window_gauges().mean(axis=0) for t in tr])
    return {"cell_shift_v": float(np.abs(mu[2] - mu[1]).max()), "side_shift_v": float(np.abs(mu[1] - mu[0]).max()),
            "offset_std_v": float(p.variability.gauge_offset_v),
            "drift_v_per_s": float(p.variability.gauge_drift_v_per_s)}


def task3(gen: Generator, ss: int, source: str, n_train: int, n_test: int) -> dict[str, Any]:
    """Train on o = +-3 (n_train each), test o = +4 (n_test), decoding over all nine cells; the live
    demo with this seed set's readout."""
    tr = gen.make(_dataset(ss, "task3_train", source, "bending", "bar", [BAR_MASS_G], ["-3", "+3"], n_train,
                           ["gauges"], "Task III training: o = +-3"))
    te = gen.make(_dataset(ss, "task3_test", source, "bending", "bar", [BAR_MASS_G], ["+4"], n_test,
                           ["gauges"], "Task III test: o = +4 (unseen)"))
    ex = gen.load([tr, te], "bending", 3.0)
    out: dict[str, Any] = {}
    for rep in ("summary", "raw"):
        res = train_test_by_label(ex.trials, None, "bar", ["-3", "+3"], ["+4"], representation=rep,
                                  candidates=BAR_ALL)
        d = _protocol_summary(res)
        d["decoded_as"] = {l: int(sum(p == l for p in res.predicted)) for l in BAR_ALL if l in res.predicted}
        d["cells"] = res.exact_cell_accuracy().counts
        d["heavy"] = int((res.outputs[:, 0] > TASK3_HEAVY_Y).sum())
        out[rep] = d
    out["spread"] = task3_spread(gen, ss, source, n_train, n_test)
    # labels come as the bag reader gives them ("-3" is the int -3, "+3" the string): compare keys
    train_idx = [i for i, l in enumerate(ex.labels) if _bar_key(l) in ("-3", "+3")]
    ro = Readout("summary").fit_labels([ex.trials[i] for i in train_idx], [ex.labels[i] for i in train_idx], "bar")
    gen.forget([tr, te])
    out["demo"] = live_demo(ro, dataset_seed(ss, "task3_demo"))
    out["demo"]["train_labels"] = {k: sum(_bar_key(ex.labels[i]) == k for i in train_idx) for k in ("-3", "+3")}
    d = out["demo"]
    log(f"seed set {ss} Task III: summary {out['summary']['counts']} decoded +4, {out['summary']['heavy']} "
        f"beyond +{TASK3_HEAVY_Y:g}; demo ybar {d['ybar']:+.2f}, static tilt {d['static_first']:.2f} -> "
        f"{d['static_second']:.2f} deg, step-wise {d['tilt_first']:.2f} -> {d['tilt_second']:.2f} deg")
    return out


def task3_spread(gen: Generator, ss: int, source: str, n_train: int, n_test: int) -> dict[str, list]:
    """Task III (summary) on TASK3_SPREAD_PAIRS more training/test dataset pairs of the seed set:
    how much its numbers depend on which 28 training and 10 test trials were drawn."""
    out: dict[str, list] = {"exact": [], "heavy": [], "ybar": []}
    for k in range(TASK3_SPREAD_PAIRS):
        tr = gen.make(_dataset(ss, f"task3_spread_train_{k}", "memory", "bending", "bar", [BAR_MASS_G], ["-3", "+3"],
                               n_train, ["gauges"], f"Task III spread, pair {k}: training"))
        te = gen.make(_dataset(ss, f"task3_spread_test_{k}", "memory", "bending", "bar", [BAR_MASS_G], ["+4"], n_test,
                               ["gauges"], f"Task III spread, pair {k}: +4 test"))
        ex = gen.load([tr, te], "bending", 3.0)
        gen.forget([tr, te])
        res = train_test_by_label(ex.trials, None, "bar", ["-3", "+3"], ["+4"], representation="summary",
                                  candidates=BAR_ALL)
        out["exact"].append(int(res.correct))
        out["heavy"].append(int((res.outputs[:, 0] > TASK3_HEAVY_Y).sum()))
        out["ybar"].append(float(res.outputs[:, 0].mean()))
    return out


def static_tilts(regrasp_cells: float) -> dict[str, Any]:
    """Static-equilibrium tilt of the nominal rig (``physics.static_tilt_deg``): 60 g at o = +4 with
    the grasp at the bar's centre, and after moving the grasp ``regrasp_cells`` (signed, the
    demo's direction). A regrasp away from the payload leaves it at o = 4 - regrasp_cells; when
    that is off the bar's positions the tilt is NaN (the regrasp failed)."""
    p = SimParams.default("bending")
    rig = RigModel(p, "bar")
    first = static_tilt_deg(rig, TrialSpec.make("bar", BAR_MASS_G, "+4", grasp_cell=0.0, params=p))
    o2 = 4 - regrasp_cells
    try:
        spec2 = TrialSpec.make("bar", BAR_MASS_G, f"{o2:+g}", grasp_cell=regrasp_cells, params=p)
        second, note = static_tilt_deg(rig, spec2), ""
    except SimParamError as exc:
        second, note = float("nan"), f"no static tilt after the regrasp: {exc}"
    return {"static_first": first, "static_second": second, "static_label_after": f"{o2:+g}",
            "static_note": note}


def live_demo(readout: Readout, seed: int) -> dict[str, Any]:
    """The Task III demo on the step-wise simulator: 60 g at o=+4, grasp at the bar's centre,
    shake at the live graph's grasp-to-shake time, infer o with the readout, release, regrasp
    ``regrasp_cells`` toward the inferred side; the tilt at the end of the ringdown (when the
    sequencer reads it) and settled after the regrasp, and the static tilt of that regrasp (batch)."""
    p = SimParams.default("bending")
    sim = RigSim(p, "bar", seed=seed)

    def settle_tilt(steps: int = 4000, avg_steps: int = 1000) -> float:
        sim.step(steps - avg_steps)
        vals = []
        for _ in range(avg_steps // 50):
            sim.step(50)
            vals.append(sim.truth()["tilt_deg"])
        return float(np.mean(vals))

    try:
        sim.set_object(BAR_MASS_G, "+4", grasp_cell=0.0)
        sim.set_targets(gripper=sim.gripper_closed)
        while not sim.holding:        # the fingers close (the MG90S slews)
            sim.step(1)
        # the shake comes when it comes in the live graph and in every generated trial: the
        # grasp-to-shake time (the lift and the settle), then the trial's rest before the impulse
        sim.step(int(round((p.timing.load_age_s + p.timing.rest_s) / p.timing.timestep)))
        ev = sim.start_impulse()
        out = sim.step(ev.window_end_sample - sim.sample + 20)
        i0 = ev.shake_end_sample - out.first_sample_index
        win = out.gauges[i0:i0 + 3000]
        # the tilt before the regrasp: at the end of the ringdown, as the sequencer reads it
        tilt1 = float(sim.truth()["tilt_deg"])
        trial = Trial(win, p.gauges.rate_hz, p.gauge_channel_names(), trial_id="demo", sensing="bending")
        ybar = readout.predict_one(trial)
        decoded = readout.decode(ybar[None, :], candidates=BAR_ALL).labels[0]
        direction = 1.0 if ybar[0] > 0 else -1.0
        sim.set_targets(gripper=0.0)
        sim.step(400)
        sim.grasp_cell += direction * p.regrasp_cells
        sim.set_targets(gripper=sim.gripper_closed)
        tilt2 = settle_tilt()
        label_after = sim.truth()["label"]
    finally:
        sim.close()
    return {"seed": seed, "ybar": float(ybar[0]), "decoded": decoded, "regrasp_cells": direction * p.regrasp_cells,
            "label_after": label_after, "tilt_first": tilt1, "tilt_second": tilt2,
            **static_tilts(direction * p.regrasp_cells)}


def fig6a(gen: Generator, ss: int, source: str, n_train: int, n_test: int) -> dict[str, Any]:
    """Regression: train o = -3, -1, +1, +3, test o = +-2; exact-cell accuracy over -3..+3."""
    tr = gen.make(_dataset(ss, "fig6a_train", source, "bending", "bar", [BAR_MASS_G], ["-3", "-1", "+1", "+3"],
                           n_train, ["gauges"], "Fig. 6A training: o = -3, -1, +1, +3"))
    te = gen.make(_dataset(ss, "fig6a_test", source, "bending", "bar", [BAR_MASS_G], ["-2", "+2"], n_test,
                           ["gauges"], "Fig. 6A test: o = +-2"))
    ex = gen.load([tr, te], "bending", 3.0)
    out: dict[str, Any] = {}
    for rep in ("summary", "raw"):
        res = train_test_by_label(ex.trials, None, "bar", ["-3", "-1", "+1", "+3"], ["-2", "+2"],
                                  representation=rep)
        cell = res.exact_cell_accuracy(cells=range(-3, 4))
        d = _protocol_summary(res)
        d.update(exact_cell=cell.accuracy, exact_cell_counts=cell.counts, chance=cell.chance,
                 sigma=max(d["regression"][l][1] for l in ("-2", "+2")))
        out[rep] = d
    gen.forget([tr, te])
    log(f"seed set {ss} Fig. 6A: summary exact-cell {out['summary']['exact_cell_counts']}, "
        + ", ".join(f"{l}: {m:+.2f}+-{s:.2f}" for l, (m, s, _n) in out["summary"]["regression"].items()))
    return out


def fig6b(gen: Generator, ss: int, source: str, n_bar: int, n_cross: int, windows: Sequence[float],
          ringdown_s: float, with_cross: bool) -> dict[str, Any]:
    """Accuracy vs window length on datasets with a longer ringdown: bar LOO (o = +-2, +-3) raw and
    summary, and (full run) Task I bending 40 g balanced LOO raw."""
    timing = {"ringdown_s": ringdown_s, "window_s": ringdown_s}
    out: dict[str, Any] = {"windows": list(windows), "curves": {}}
    bar = gen.make(_dataset(ss, "fig6b_bar", source, "bending", "bar", [BAR_MASS_G], TASK2_CANDIDATES, n_bar,
                            ["gauges"], f"Fig. 6B: o = +-2, +-3 with a {ringdown_s:g} s ringdown", timing))
    full = gen.load([bar], "bending", None)
    for rep in ("summary", "raw"):
        rows = window_sweep(full.trials, None, "bar", windows, protocol=leave_one_out, representation=rep,
                            candidates=TASK2_CANDIDATES)
        out["curves"][f"bar LOO {rep} (o = +-2, +-3)"] = [[r.window_s, r.correct, r.total] for r in rows]
    gen.forget([bar])
    if with_cross:
        cr = gen.make(_dataset(ss, "fig6b_cross40", source, "bending", "cross", [40.0], None, n_cross, ["gauges"],
                               f"Fig. 6B: Task I bending 40 g with a {ringdown_s:g} s ringdown", timing))
        fullc = gen.load([cr], "bending", None)
        rows = window_sweep(fullc.trials, None, "cross", windows, representation="raw")
        out["curves"]["cross 40 g balanced LOO raw (Task I)"] = [[r.window_s, r.correct, r.total] for r in rows]
        gen.forget([cr])
    for k, v in out["curves"].items():
        log(f"seed set {ss} Fig. 6B {k}: " + " ".join(f"{w:g}s:{c}/{t}" for w, c, t in v))
    return out


def run_seed_set(gen: Generator, ss: int, source: str, cfg: dict[str, Any]) -> dict[str, Any]:
    """Every experiment of the report on the datasets of one seed set."""
    log(f"seed set {ss} ({source}): dataset seeds {SEED_SET_STRIDE * ss + 1}..{SEED_SET_STRIDE * ss + 999}")
    res: dict[str, Any] = {"seed_set": ss, "source": source, "seeds": seed_table(ss)}
    res["task1"] = task1(gen, ss, source, cfg["t1_masses"], cfg["per_class"])
    res["task2"] = task2(gen, ss, source, cfg["t2_n"])
    res["task3"] = task3(gen, ss, source, *cfg["t3"])
    res["fig6a"] = fig6a(gen, ss, source, *cfg["f6a"])
    n_bar, n_cross, windows, ringdown, with_cross = cfg["f6b"]
    res["fig6b"] = fig6b(gen, ss, source, n_bar, n_cross, windows, ringdown, with_cross)
    res["beyond"] = beyond.run(gen, ss, source, cfg["per_class"], cfg["t1_masses"], cfg["t2_n"] + 4, cfg["t3"])
    res["fusion"] = beyond_fusion.run(gen, ss, cfg["per_class"]["bending"], cfg["t2_n"], cfg["t3"])
    log(f"seed set {ss} fused sensing: " + "; ".join(
        f"{case} " + " ".join(f"{s}/{rep} {v['correct']}/{v['total']}" for s, reps in r.items()
                              for rep, v in reps.items())
        for case, r in res["fusion"].items()))
    res["drift"] = beyond_drift.run(gen, ss, quick=cfg["drift_quick"])
    log(f"seed set {ss} drift: " + "; ".join(
        f"{task} {name} " + "/".join(f"{100 * a:.0f}" for a in c) for task, r in res["drift"].items()
        for name, c in r["curves"].items() if name in ("frozen", "full refit")))
    return res


def seed_set_results(res: dict[str, Any]) -> list[dict[str, Any]]:
    """The per-seed-set results of a report (``res["sets"]``, one :func:`run_seed_set` result
    each), in seed-set order."""
    return [res["sets"][str(s)] for s in res["seed_sets"]]

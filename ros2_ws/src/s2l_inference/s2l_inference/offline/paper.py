"""``s2l-paper --out DIR [--quick] [--seed-sets S...]``: the paper's experiments on the simulated rig.

Every result is measured on several *seed sets* (default 1..5, :mod:`.paper_targets`): one seed
set generates every dataset of the report once, with its own dataset seeds (1000 * s + k), none of
them among the seeds the simulator was tuned on (>= 900000, ``s2l-sim calibrate``). Each row of
the issue-10 target table is reported as mean +- std over the seed sets with the per-seed values,
the paper's number, the target and met / not met.

Datasets are simulated by the rig's own code. The first seed set (``--bag-sets``) goes the way
recorded data goes: ``s2l_drivers.sim.dataset.generate_bag`` (``s2l-sim generate``) writes a
rosbag2 MCAP bag, :mod:`.bag_trials` cuts it; the other seed sets are simulated with the same
``BatchSimulator`` and cut in memory by the same rules (:mod:`.paper_data`; identical trials,
tested), which is ~5x faster. The readout, protocols and analyses are the readout core's. The
live demo (Task III) runs the step-wise simulator (``RigSim``); the tilt row uses the static
equilibrium of the rig (``s2l_drivers.sim.physics.static_tilt_deg``). Nothing is tuned here.

Writes ``DIR/README.md`` (summary table, then paper vs simulation per experiment, findings, the
datasets, the run log), PNG figures, ``DIR/results.json`` (every number) and
``DIR/datasets/<name>.yaml`` (seed, trial table and complete parameter set of every dataset).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np
from s2l_common.labels import label_key
from s2l_common.plain_data import jsonable

from ..core import (
    Readout, Trial, balanced_loo, leave_one_out, pls_raw, pls_summary, spectral_fisher_ratio,
    train_test_by_label, window_sweep,
)
from . import paper_targets as T
from .paper_data import Dataset, Generator
from .paper_targets import PAPER, RowResult, dataset_seed, seed_table

TASK2_CANDIDATES = ["-3", "-2", "+2", "+3"]
BAR_ALL = ["-4", "-3", "-2", "-1", "0", "+1", "+2", "+3", "+4"]
FISHER_BAND_HZ = (0.0, 15.0)   # up to the camera's Nyquist frequency, the same band for both sensings
BAR_MASS_G = 60.0              # Task III's payload; the paper gives none for Task II / Fig. 6
FIG6B_SUMMARY_CURVE = "bar LOO summary (o = +-2, +-3)"

#: trial counts of a full and a --quick run
CONFIGS = {
    "full": dict(t1_masses=[100.0, 40.0, 20.0], per_class={"bending": 20, "camera": 12}, t2_n=6,
                 t3=(14, 10), f6a=(6, 8), f6b=(10, 20, [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0], 6.0, True)),
    "quick": dict(t1_masses=[100.0, 20.0], per_class={"bending": 3, "camera": 3}, t2_n=3, t3=(3, 3),
                  f6a=(2, 3), f6b=(3, 0, [1.0, 2.0, 3.0], 3.0, False)),
}


class _RunLog:
    """Stage lines on stderr (progress), kept with their time for the report's run log."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.t0 = time.perf_counter()
        self.lines: List[str] = []

    def __call__(self, msg: str) -> None:
        line = f"[{time.perf_counter() - self.t0:6.1f} s] {msg}"
        self.lines.append(line)
        print(f"s2l-paper: {line}", file=sys.stderr, flush=True)


_log = _RunLog()


def _dataset(ss: int, key: str, source: str, arm: str, container: str, masses: List[float],
             positions: Optional[List[str]], n: int, sensors: List[str], purpose: str,
             timing: Optional[Dict[str, float]] = None) -> Dataset:
    """A dataset of seed set ``ss``, named ``s<ss>_<key>``, seeded by the seed-set mapping."""
    return Dataset(f"s{ss}_{key}", key, ss, arm, container, masses, positions, n, dataset_seed(ss, key),
                   sensors, dict(timing or {}), purpose, source)


# ------------------------------------------------------------------------ experiments (one seed set)


def task1(gen: Generator, ss: int, source: str, masses: Sequence[float],
          per_class: Dict[str, int]) -> Dict[str, Any]:
    """Cross container, balanced LOO, bending (4-module arm, 12 gauges) and camera (3-module arm,
    19 markers), raw readout as in the paper (summary reported too); confusion and J_m(f) /
    A_m of every dataset."""
    out: Dict[str, Any] = {"rows": [], "confusion": {}, "fisher": {}}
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
        _log(f"seed set {ss} Task I {sensing}: raw " + ", ".join(
            f"{r['mass_g']:g} g {r['raw']}/{r['total']}" for r in out["rows"] if r["sensing"] == sensing)
             + ", A_m " + " ".join(f"{f['A']:.2f}" for f in out["fisher"].values() if f["sensing"] == sensing))
    return out


def _ybar_rows(res) -> List[Dict[str, Any]]:
    return [{"trial_id": t, "label": l, "ybar": float(o[0]), "predicted": p}
            for t, l, o, p in zip(res.trial_ids, res.labels, res.outputs, res.predicted)]


def _sign_correct(res) -> int:
    truth = np.array([res.scheme.vector(l)[0] for l in res.labels])
    return int((np.sign(res.outputs[:, 0]) == np.sign(truth)).sum())


def _protocol_summary(res) -> Dict[str, Any]:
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


def task2(gen: Generator, ss: int, source: str, n: int) -> Dict[str, Any]:
    """Bar, 60 g: LOO at +-2 and at +-3 (12 trials each), raw vs summary; interpolation (train +-3,
    test +-2 and +-3); PLS of raw vs summary on all 24 trials."""
    out: Dict[str, Any] = {}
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
    _log(f"seed set {ss} Task II: " + ", ".join(f"{k} {v['counts']}" for k, v in out.items() if k != "pls"))
    return out


def bar_signal_diagnosis() -> Dict[str, float]:
    """How large the bar's COM cue is in the simulator: the ideal rig's (noise-free, nominal)
    window-mean gauge shift for one cell (+2 -> +3) and for the side (-2 -> +2), against the
    per-trial gauge offset spread of the variability model. A physics diagnostic on the
    BatchSimulator directly (3 nominal trials), not a dataset."""
    from s2l_drivers.sim.batch import BatchSimulator
    from s2l_drivers.sim.params import SimParams, TrialSpec

    p = SimParams.default("bending")
    with BatchSimulator(p, "bar") as sim:
        tr = sim.simulate([TrialSpec.make("bar", BAR_MASS_G, l, params=p) for l in ("-2", "+2", "+3")],
                          seed=0, nominal=True, sensors=("gauges",))
    mu = np.array([t.window_gauges().mean(axis=0) for t in tr])
    return {"cell_shift_v": float(np.abs(mu[2] - mu[1]).max()), "side_shift_v": float(np.abs(mu[1] - mu[0]).max()),
            "offset_std_v": float(p.variability.gauge_offset_v),
            "drift_v_per_s": float(p.variability.gauge_drift_v_per_s)}


def task3(gen: Generator, ss: int, source: str, n_train: int, n_test: int) -> Dict[str, Any]:
    """Train on o = +-3 (n_train each), test o = +4 (n_test), decoding over all nine cells; the live
    demo with this seed set's readout."""
    tr = gen.make(_dataset(ss, "task3_train", source, "bending", "bar", [BAR_MASS_G], ["-3", "+3"], n_train,
                           ["gauges"], "Task III training: o = +-3"))
    te = gen.make(_dataset(ss, "task3_test", source, "bending", "bar", [BAR_MASS_G], ["+4"], n_test,
                           ["gauges"], "Task III test: o = +4 (unseen)"))
    ex = gen.load([tr, te], "bending", 3.0)
    out: Dict[str, Any] = {}
    for rep in ("summary", "raw"):
        res = train_test_by_label(ex.trials, None, "bar", ["-3", "+3"], ["+4"], representation=rep,
                                  candidates=BAR_ALL)
        d = _protocol_summary(res)
        d["decoded_as"] = {l: int(sum(p == l for p in res.predicted)) for l in BAR_ALL if l in res.predicted}
        d["cells"] = res.exact_cell_accuracy().counts
        d["heavy"] = int((res.outputs[:, 0] > T.TASK3_HEAVY_Y).sum())
        out[rep] = d
    # labels come as the bag reader gives them ("-3" is the int -3, "+3" the string): compare keys
    train_idx = [i for i, l in enumerate(ex.labels) if label_key(l) in ("-3", "+3")]
    ro = Readout("summary").fit_labels([ex.trials[i] for i in train_idx], [ex.labels[i] for i in train_idx], "bar")
    gen.forget([tr, te])
    out["demo"] = live_demo(ro, dataset_seed(ss, "task3_demo"))
    out["demo"]["train_labels"] = {k: sum(label_key(ex.labels[i]) == k for i in train_idx) for k in ("-3", "+3")}
    d = out["demo"]
    _log(f"seed set {ss} Task III: summary {out['summary']['counts']} decoded +4, {out['summary']['heavy']} "
         f"beyond +{T.TASK3_HEAVY_Y:g}; demo ybar {d['ybar']:+.2f}, static tilt {d['static_first']:.2f} -> "
         f"{d['static_second']:.2f} deg, step-wise {d['tilt_first']:.2f} -> {d['tilt_second']:.2f} deg")
    return out


def static_tilts(regrasp_cells: float) -> Dict[str, Any]:
    """Static-equilibrium tilt of the nominal rig (``physics.static_tilt_deg``): 60 g at o = +4 with
    the grasp at the bar's centre, and after moving the grasp ``regrasp_cells`` (signed, the
    demo's direction). A regrasp away from the payload leaves it at o = 4 - regrasp_cells; when
    that is off the bar's positions the tilt is NaN (the regrasp failed)."""
    from s2l_drivers.sim.model import RigModel
    from s2l_drivers.sim.params import SimParams, SimParamError, TrialSpec
    from s2l_drivers.sim.physics import static_tilt_deg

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


def live_demo(readout: Readout, seed: int) -> Dict[str, Any]:
    """The Task III demo on the step-wise simulator: 60 g at o=+4, grasp at the bar's centre,
    shake, infer o with the readout, release, regrasp ``regrasp_cells`` toward the inferred side;
    the settled tilt before and after, and the static tilt of that regrasp (batch)."""
    from s2l_drivers.sim.params import SimParams
    from s2l_drivers.sim.stepper import RigSim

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
        tilt1 = settle_tilt()
        ev = sim.start_impulse()
        out = sim.step(ev.window_end_sample - sim.sample + 20)
        i0 = ev.shake_end_sample - out.first_sample_index
        win = out.gauges[i0:i0 + 3000]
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


def fig6a(gen: Generator, ss: int, source: str, n_train: int, n_test: int) -> Dict[str, Any]:
    """Regression: train o = -3, -1, +1, +3, test o = +-2; exact-cell accuracy over -3..+3."""
    tr = gen.make(_dataset(ss, "fig6a_train", source, "bending", "bar", [BAR_MASS_G], ["-3", "-1", "+1", "+3"],
                           n_train, ["gauges"], "Fig. 6A training: o = -3, -1, +1, +3"))
    te = gen.make(_dataset(ss, "fig6a_test", source, "bending", "bar", [BAR_MASS_G], ["-2", "+2"], n_test,
                           ["gauges"], "Fig. 6A test: o = +-2"))
    ex = gen.load([tr, te], "bending", 3.0)
    out: Dict[str, Any] = {}
    for rep in ("summary", "raw"):
        res = train_test_by_label(ex.trials, None, "bar", ["-3", "-1", "+1", "+3"], ["-2", "+2"],
                                  representation=rep)
        cell = res.exact_cell_accuracy(cells=range(-3, 4))
        d = _protocol_summary(res)
        d.update(exact_cell=cell.accuracy, exact_cell_counts=cell.counts, chance=cell.chance,
                 sigma=max(d["regression"][l][1] for l in ("-2", "+2")))
        out[rep] = d
    gen.forget([tr, te])
    _log(f"seed set {ss} Fig. 6A: summary exact-cell {out['summary']['exact_cell_counts']}, "
         + ", ".join(f"{l}: {m:+.2f}+-{s:.2f}" for l, (m, s, _n) in out["summary"]["regression"].items()))
    return out


def fig6b(gen: Generator, ss: int, source: str, n_bar: int, n_cross: int, windows: Sequence[float],
          ringdown_s: float, with_cross: bool) -> Dict[str, Any]:
    """Accuracy vs window length on datasets with a longer ringdown: bar LOO (o = +-2, +-3) raw and
    summary, and (full run) Task I bending 40 g balanced LOO raw."""
    timing = {"ringdown_s": ringdown_s, "window_s": ringdown_s}
    out: Dict[str, Any] = {"windows": list(windows), "curves": {}}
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
        _log(f"seed set {ss} Fig. 6B {k}: " + " ".join(f"{w:g}s:{c}/{t}" for w, c, t in v))
    return out


def run_seed_set(gen: Generator, ss: int, source: str, cfg: Dict[str, Any]) -> Dict[str, Any]:
    """Every experiment of the report on the datasets of one seed set."""
    _log(f"seed set {ss} ({source}): dataset seeds {T.SEED_SET_STRIDE * ss + 1}..{T.SEED_SET_STRIDE * ss + 999}")
    res: Dict[str, Any] = {"seed_set": ss, "source": source, "seeds": seed_table(ss)}
    res["task1"] = task1(gen, ss, source, cfg["t1_masses"], cfg["per_class"])
    res["task2"] = task2(gen, ss, source, cfg["t2_n"])
    res["task3"] = task3(gen, ss, source, *cfg["t3"])
    res["fig6a"] = fig6a(gen, ss, source, *cfg["f6a"])
    n_bar, n_cross, windows, ringdown, with_cross = cfg["f6b"]
    res["fig6b"] = fig6b(gen, ss, source, n_bar, n_cross, windows, ringdown, with_cross)
    return res


# ------------------------------------------------------------------------ the target table


def summary_rows(sets: Sequence[Dict[str, Any]]) -> List[RowResult]:
    """The target table's rows, judged on the per-seed-set results ``sets`` (in seed-set order)."""
    rows: List[RowResult] = []
    for sensing, lighter_harder in (("bending", True), ("camera", False)):
        t1 = [[r for r in s["task1"]["rows"] if r["sensing"] == sensing] for s in sets]
        per = {r["mass_g"]: [next(x["raw"] for x in rs if x["mass_g"] == r["mass_g"]) for rs in t1] for r in t1[0]}
        rows.append(T.judge_task1(sensing, per, t1[0][0]["total"], lighter_harder))
    am = {sensing: [{f["mass_g"]: f["A"] for f in s["task1"]["fisher"].values() if f["sensing"] == sensing}
                    for s in sets] for sensing in ("bending", "camera")}
    rows.append(T.judge_am_falls(am))
    for key in ("pm2", "pm3", "interp"):
        rows.append(T.judge_task2(key, [s["task2"][f"{key}_summary"]["correct"] for s in sets],
                                  [s["task2"][f"{key}_raw"]["correct"] for s in sets],
                                  sets[0]["task2"][f"{key}_summary"]["total"]))
    t3 = [s["task3"]["summary"] for s in sets]
    rows.append(T.judge_task3([d["heavy"] for d in t3], [d["correct"] for d in t3],
                              [d["regression"]["+4"][0] for d in t3], t3[0]["total"]))
    f6 = [s["fig6a"]["summary"] for s in sets]
    rows.append(T.judge_fig6a([d["exact_cell"] for d in f6], [d["sigma"] for d in f6]))
    curves = [s["fig6b"]["curves"][FIG6B_SUMMARY_CURVE] for s in sets]
    rows.append(T.judge_fig6b([w for w, _c, _t in curves[0]], [[c / t for _w, c, t in cv] for cv in curves]))
    demos = [s["task3"]["demo"] for s in sets]
    rows.append(T.judge_tilt([d["static_first"] for d in demos], [d["static_second"] for d in demos]))
    return rows


def summary_table(rows: Sequence[RowResult]) -> List[str]:
    """The summary table (Markdown lines): row | paper | target | simulated (per seed) | met?"""
    out = ["| result | paper | target | simulated: mean ± std (per seed set) | met? |",
           "|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r.result} | {r.paper} | {r.target} | {r.simulated} ({'; '.join(r.per_seed)}) | "
                   f"{'**met**' if r.met else '**not met**'}: {r.why} |")
    return out


# ------------------------------------------------------------------------ findings


def findings(res: Dict[str, Any]) -> List[str]:
    """Plain statements, each computed from the numbers of the report (no hand-written results)."""
    f: List[str] = []
    sets = [res["sets"][str(s)] for s in res["seed_sets"]]
    rows = {r["key"]: r for r in res["rows"]}
    n = len(sets)
    met = [r for r in res["rows"] if r["met"]]
    f.append(f"{len(met)} of {len(res['rows'])} target rows met over {n} seed set(s)"
             + (" (fewer than five seed sets: indicative only)" if n < 5 else "")
             + ("; not met: " + "; ".join(r["result"] for r in res["rows"] if not r["met"])
                if len(met) < len(res["rows"]) else "") + ".")
    t1 = [r for r in res["rows"] if r["key"] in ("task1_bending", "task1_camera")]
    worst = max(((r, m, d) for r in t1 for m, d in r["values"]["diff_pp"].items()), key=lambda x: abs(x[2]))
    stds = [v for r in t1 for v in r["values"]["std"].values() if np.isfinite(v)]
    f.append(f"Task I: the largest deviation of a mean from the paper is "
             f"{worst[0]['key'].split('_')[1]} {worst[1]} g, {worst[2]:+.1f} pp"
             + (f"; the std over seed sets is up to {max(stds):.1f} trials" if stds else "") + ".")
    am = rows["task1_am"]["values"]
    f.append("A_m: " + "; ".join(f"{s} mean {'falls' if am['mean_falls'][s] else 'does NOT fall'} with the mass "
                                 f"({sum(am['falls_per_seed'][s])}/{n} seed sets fall)" for s in am["mean"]) + ".")
    for key, name in (("pm2", "+-2"), ("pm3", "+-3"), ("interp", "interpolation")):
        sr = [s["task2"][f"{key}_raw"]["sign_correct"] for s in sets]
        ss_ = [s["task2"][f"{key}_summary"]["sign_correct"] for s in sets]
        v = rows[f"task2_{key}"]["values"]
        f.append(f"Task II {name}: summary {v['summary_mean']:.1f}/{v['total']} vs raw {v['raw_mean']:.1f}/{v['total']} "
                 f"correct (sign right: summary {np.mean(ss_):.1f}, raw {np.mean(sr):.1f}); summary better than raw "
                 f"in {sum(a > b for a, b in zip(v['summary'], v['raw']))}/{n} seed sets.")
    sep = [(s["task2"]["pls"]["separation_summary"], s["task2"]["pls"]["separation_raw"]) for s in sets]
    pls0 = sets[0]["task2"]["pls"]
    f.append(f"Task II PLS: summary clusters better separated than raw in {sum(a > b for a, b in sep)}/{n} seed sets "
             f"(mean {np.mean([a for a, _ in sep]):.2f} vs {np.mean([b for _, b in sep]):.2f}); PLS is fitted "
             f"in-sample, and with {pls0['raw_dims']} raw dimensions for {len(pls0['y'])} trials the raw scores can "
             "separate classes that a held-out readout cannot.")
    dec: Dict[str, int] = {}
    for s in sets:
        for k, v in s["task3"]["summary"]["decoded_as"].items():
            dec[k] = dec.get(k, 0) + v
    f.append(f"Task III: the summary readout's +4 tests were decoded as {dict(sorted(dec.items()))} over all seed "
             f"sets; {rows['task3']['why']}.")
    demos = [s["task3"]["demo"] for s in sets]
    tilt = rows["tilt"]["values"]
    f.append(f"Tilt: static equilibrium {tilt['first_mean']:.2f} -> {tilt['second_mean']:.2f} deg, "
             f"the step-wise demo settles at {np.mean([d['tilt_first'] for d in demos]):.2f} -> "
             f"{np.mean([d['tilt_second'] for d in demos]):.2f} deg (paper 43.15 -> 21.51); the demo's regrasp went "
             f"toward the payload in {sum(d['regrasp_cells'] > 0 for d in demos)}/{n} seed sets.")
    for d in demos:
        if d.get("static_note"):
            f.append(f"Demo seed {d['seed']}: {d['static_note']}.")
    f.append(f"Fig. 6A: {rows['fig6a']['why']} (paper 55 %, sigma 0.16-0.22).")
    for name in sets[0]["fig6b"]["curves"]:
        acc = np.mean([[c / t for _w, c, t in s["fig6b"]["curves"][name]] for s in sets], axis=0)
        v = T.window_curve_verdict(sets[0]["fig6b"]["windows"], acc)
        bests = [T.window_curve_verdict(s["fig6b"]["windows"], [c / t for _w, c, t in s["fig6b"]["curves"][name]])
                 ["best_window_s"] for s in sets]
        f.append(f"Fig. 6B {name}: the mean curve is best at {v['best_window_s']:g} s (paper: 3 s); per seed set "
                 f"best at {', '.join(f'{b:g}' for b in bests)} s.")
    dg = res.get("bar_diagnosis")
    if dg:
        ratio = dg["cell_shift_v"] / dg["offset_std_v"] if dg["offset_std_v"] > 0 else float("inf")
        line = (f"Bar signal (nominal rig, no variability): one cell (+2 -> +3) moves the window-mean gauge "
                f"voltage by at most {dg['cell_shift_v']:.3f} V (strongest channel), the side (-2 -> +2) by "
                f"{dg['side_shift_v']:.3f} V; the variability model gives every trial a gauge offset of "
                f"{dg['offset_std_v']:.2f} V std per channel (plus {1000 * dg['drift_v_per_s']:.1f} mV/s drift), "
                f"so one cell is {ratio:.2f} offset std.")
        bar_rows = [r for r in res["rows"] if r["key"].startswith(("task2", "task3", "fig6"))]
        failed = [r["result"] for r in bar_rows if not r["met"]]
        if failed and ratio < 1.0:
            line += (" The window mean, the largest COM cue, then tells the side but not the cell, so the "
                     "bar's distances rest on the ringdown's shape; that is consistent with the bar rows not met "
                     f"({len(failed)} of {len(bar_rows)}). s2l-paper tunes nothing.")
        f.append(line)
    return f


# ------------------------------------------------------------------------ main


def _sources(seed_sets: Sequence[int], bag_sets: int) -> Dict[int, str]:
    """Seed set -> "bags" for the first ``bag_sets`` seed sets, "memory" for the others."""
    if bag_sets < 0:
        raise ValueError(f"--bag-sets must be >= 0, got {bag_sets}")
    return {s: ("bags" if i < bag_sets else "memory") for i, s in enumerate(seed_sets)}


def run(out: Path, quick: bool, seed_sets: Sequence[int] = T.DEFAULT_SEED_SETS, keep_data: Optional[Path] = None,
        progress: bool = True, command: str = "s2l-paper", bag_sets: int = 1) -> Dict[str, Any]:
    """The whole report into ``out``; returns everything that results.json holds."""
    from .paper_report import figures, write_readme

    t0 = time.perf_counter()
    seed_sets = T.check_seed_sets(seed_sets)
    sources = _sources(seed_sets, bag_sets)
    out.mkdir(parents=True, exist_ok=True)
    for old in list(out.glob("*.png")) + list((out / "datasets").glob("*.yaml")):
        old.unlink()
    _log.reset()
    work_ctx = None
    if keep_data is not None:
        if keep_data.exists():
            raise SystemExit(f"s2l-paper: --keep-data {keep_data} already exists; choose a new folder")
        workdir = keep_data
        workdir.mkdir(parents=True)
    else:
        work_ctx = tempfile.TemporaryDirectory(prefix="s2l-paper-")
        workdir = Path(work_ctx.name)
    gen = Generator(workdir, out, progress, log=_log)
    cfg = CONFIGS["quick" if quick else "full"]
    try:
        _log(f"start: {'quick' if quick else 'full'} run, evaluation seed sets {seed_sets} "
             f"(bags: {[s for s in seed_sets if sources[s] == 'bags']}), tuning seeds {T.TUNING_SEEDS_TEXT}, "
             f"bags in {workdir}")
        res: Dict[str, Any] = {"quick": quick, "seed_sets": seed_sets, "tuning_seeds": T.TUNING_SEEDS_TEXT,
                               "sources": {str(s): v for s, v in sources.items()}, "sets": {}}
        for ss in seed_sets:
            res["sets"][str(ss)] = run_seed_set(gen, ss, sources[ss], cfg)
        sets = [res["sets"][str(s)] for s in seed_sets]
        res["rows"] = [r.to_dict() for r in summary_rows(sets)]
        res["bar_diagnosis"] = bar_signal_diagnosis()
        res["findings"] = findings(res)
        figs = figures(res, out)
        _log(f"figures: {', '.join(figs.values())}")
        wall = time.perf_counter() - t0
        _log(f"done in {wall:.1f} s")
        res["datasets"] = [ds.describe() for ds in gen.datasets]
        res["meta"] = {"command": command, "wall_s": wall, "seed_sets": seed_sets, "quick": quick,
                       "tuning_seeds": T.TUNING_SEEDS_TEXT,
                       "machine": f"{os.cpu_count()} cores, {platform.machine()}, {platform.system()}"}
        write_readme(res, figs, gen.datasets, out, res["meta"], _log.lines)
        (out / "results.json").write_text(json.dumps(jsonable(res), indent=1))
    finally:
        if work_ctx is not None:
            work_ctx.cleanup()
    return res


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="s2l-paper", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="report folder (README.md, PNGs, results.json, datasets/)")
    ap.add_argument("--quick", action="store_true", help="few trials per dataset (a smoke test, seconds)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--seed-sets", type=int, nargs="+", metavar="S",
                   help=f"evaluation seed sets (default {' '.join(map(str, T.DEFAULT_SEED_SETS))}; "
                        f"1..{T.MAX_SEED_SET}, dataset seed = {T.SEED_SET_STRIDE} * S + k)")
    g.add_argument("--seed", type=int, help="shortcut for one seed set: --seed S = --seed-sets S")
    ap.add_argument("--bag-sets", type=int, default=1, metavar="N",
                    help="the first N seed sets go through rosbag2 bags and bag_trials, the others are "
                         "simulated in memory with identical results (default 1; more costs ~1 min each)")
    ap.add_argument("--keep-data", type=Path, help="keep the generated bags in this new folder")
    ap.add_argument("--no-progress", action="store_true", help="no tqdm bars (stage lines stay)")
    a = ap.parse_args(argv)
    seed_sets = [a.seed] if a.seed is not None else (a.seed_sets or list(T.DEFAULT_SEED_SETS))
    try:
        T.check_seed_sets(seed_sets)
        _sources(seed_sets, a.bag_sets)
    except ValueError as exc:
        ap.error(str(exc))
    args = sys.argv[1:] if argv is None else list(argv)
    command = "s2l-paper " + " ".join(args)
    res = run(Path(a.out), a.quick, seed_sets, a.keep_data, not a.no_progress, command, a.bag_sets)
    rows = [RowResult(**r) for r in res["rows"]]
    print("\n".join(summary_table(rows)))
    print(f"\n{sum(r.met for r in rows)}/{len(rows)} rows met; seed sets {seed_sets}; "
          f"wall time {res['meta']['wall_s']:.0f} s; report in {a.out}/README.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())

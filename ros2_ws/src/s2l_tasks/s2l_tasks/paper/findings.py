"""What the report concludes from its numbers: the judged target table and the findings.

Both read the per-seed-set results of :mod:`.experiments` and write nothing: the rows come from
:mod:`.judging`, every finding is a sentence computed from the numbers (no hand-written result).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .experiments import FIG6B_SUMMARY_CURVE, seed_set_results
from .judging import (
    RowResult,
    judge_am_falls,
    judge_fig6a,
    judge_fig6b,
    judge_task1,
    judge_task2,
    judge_task3,
    judge_tilt,
    window_curve_verdict,
)
from .targets import TASK3_HEAVY_Y


def summary_rows(sets: Sequence[dict[str, Any]]) -> list[RowResult]:
    """The target table's rows, judged on the per-seed-set results ``sets`` (in seed-set order)."""
    rows: list[RowResult] = []
    for sensing, lighter_harder in (("bending", True), ("camera", False)):
        t1 = [[r for r in s["task1"]["rows"] if r["sensing"] == sensing] for s in sets]
        per = {r["mass_g"]: [next(x["raw"] for x in rs if x["mass_g"] == r["mass_g"]) for rs in t1] for r in t1[0]}
        rows.append(judge_task1(sensing, per, t1[0][0]["total"], lighter_harder))
    am = {sensing: [{f["mass_g"]: f["A"] for f in s["task1"]["fisher"].values() if f["sensing"] == sensing}
                    for s in sets] for sensing in ("bending", "camera")}
    rows.append(judge_am_falls(am))
    for key in ("pm2", "pm3", "interp"):
        rows.append(judge_task2(key, [s["task2"][f"{key}_summary"]["correct"] for s in sets],
                                  [s["task2"][f"{key}_raw"]["correct"] for s in sets],
                                  sets[0]["task2"][f"{key}_summary"]["total"]))
    t3 = [s["task3"]["summary"] for s in sets]
    rows.append(judge_task3([d["heavy"] for d in t3], [d["correct"] for d in t3],
                              [d["regression"]["+4"][0] for d in t3], t3[0]["total"]))
    f6 = [s["fig6a"]["summary"] for s in sets]
    rows.append(judge_fig6a([d["exact_cell"] for d in f6], [d["sigma"] for d in f6]))
    curves = [s["fig6b"]["curves"][FIG6B_SUMMARY_CURVE] for s in sets]
    rows.append(judge_fig6b([w for w, _c, _t in curves[0]], [[c / t for _w, c, t in cv] for cv in curves]))
    demos = [s["task3"]["demo"] for s in sets]
    rows.append(judge_tilt([d["static_first"] for d in demos], [d["static_second"] for d in demos]))
    return rows


def findings(res: dict[str, Any]) -> list[str]:
    """Plain statements, each computed from the numbers of the report (no hand-written results)."""
    f: list[str] = []
    sets = seed_set_results(res)
    rows = {r["key"]: r for r in res["rows"]}
    n = len(sets)
    met = [r for r in res["rows"] if r["met"]]
    f.append(f"{len(met)} of {len(res['rows'])} target rows met over {n} seed set(s)"
             + (" (fewer than five seed sets: indicative only)" if n < 5 else "")
             + ("; not met: " + "; ".join(r["result"] for r in res["rows"] if not r["met"])
                if len(met) < len(res["rows"]) else "") + ".")
    rb = res.get("robustness")
    if rb:
        nr = len(rb["seed_sets"])
        above = {r["key"]: r for r in res["rows"]}
        flips = [f"{above[b['key']]['result']} ({'met' if above[b['key']]['met'] else 'not met'} here, "
                 f"{'met' if b['met'] else 'not met'} there, met alone in {b['met_sets']}/{nr})"
                 for b in rb["rows"] if b["key"] in above and above[b["key"]]["met"] != b["met"]]
        f.append(f"Robustness: on {nr} more seed set{'s' if nr != 1 else ''} the same table has "
                 f"{sum(b['met'] for b in rb['rows'])} of {len(rb['rows'])} rows met"
                 + ("; the verdict differs for " + "; ".join(flips) if flips else ", every verdict the same") + ".")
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
        f.append(f"Task II {name}: summary {v['summary_mean']:.1f}/{v['total']} "
                 f"vs raw {v['raw_mean']:.1f}/{v['total']} correct (sign right: summary {np.mean(ss_):.1f}, "
                 f"raw {np.mean(sr):.1f}); summary better than raw "
                 f"in {sum(a > b for a, b in zip(v['summary'], v['raw']))}/{n} seed sets.")
    sep = [(s["task2"]["pls"]["separation_summary"], s["task2"]["pls"]["separation_raw"]) for s in sets]
    pls0 = sets[0]["task2"]["pls"]
    f.append(f"Task II PLS: summary clusters better separated than raw in {sum(a > b for a, b in sep)}/{n} seed sets "
             f"(mean {np.mean([a for a, _ in sep]):.2f} vs {np.mean([b for _, b in sep]):.2f}); PLS is fitted "
             f"in-sample, and with {pls0['raw_dims']} raw dimensions for {len(pls0['y'])} trials the raw scores can "
             "separate classes that a held-out readout cannot.")
    dec: dict[str, int] = {}
    for s in sets:
        for k, v in s["task3"]["summary"]["decoded_as"].items():
            dec[k] = dec.get(k, 0) + v
    f.append(f"Task III: the summary readout's +4 tests were decoded as {dict(sorted(dec.items()))} over all seed "
             f"sets; {rows['task3']['why']}.")
    spread = [s["task3"]["spread"] for s in sets if "spread" in s["task3"]]
    if spread:
        ex = np.concatenate([x["exact"] for x in spread])
        hv = np.concatenate([x["heavy"] for x in spread])
        yb = np.concatenate([x["ybar"] for x in spread])
        total = sets[0]["task3"]["summary"]["total"]
        f.append(f"Task III on {len(ex)} more training/test dataset pairs ({len(ex) // n} per seed set, the same "
                 f"design): decoded exactly +4 in {ex.mean():.1f} ± {ex.std(ddof=1):.1f} of {total} (per pair "
                 f"{int(ex.min())}..{int(ex.max())}), beyond +{TASK3_HEAVY_Y:g} in {hv.mean():.1f}, mean ybar(+4) "
                 f"{yb.mean():+.2f} ± {yb.std(ddof=1):.2f}: the row above is judged on each seed set's first pair, "
                 "and which 28 training trials were drawn moves it by more than a cell's share.")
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
        v = window_curve_verdict(sets[0]["fig6b"]["windows"], acc)
        bests = [window_curve_verdict(s["fig6b"]["windows"], [c / t for _w, c, t in s["fig6b"]["curves"][name]])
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


__all__ = ["summary_rows", "findings"]

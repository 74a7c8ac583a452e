"""Figures and ``README.md`` of ``s2l-paper`` (the numbers come from :mod:`.paper`).

Figures show the first seed set where a figure is one dataset (confusion, per-trial outputs,
PLS) and all seed sets where a figure is a curve or a statistic (A_m, Task III outputs,
Fig. 6A/6B). The README starts with the summary table (every row of the target table, met or
not), then one section per experiment with the per-seed-set values, the findings, the datasets
and the run log.
"""

from __future__ import annotations

import platform
from pathlib import Path
from typing import Any, Dict, List, Sequence

import numpy as np

from s2l_inference.core._version import __version__

from . import judging as T
from .experiments import BAR_MASS_G, FISHER_BAND_HZ as FISHER_BAND, summary_table
from .judging import PAPER, RowResult, fmt_pm


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plt.rcParams.update({"font.size": 9, "axes.titlesize": 9, "figure.dpi": 100})
    return plt


def _save(fig, path: Path) -> str:
    fig.savefig(path, dpi=100, bbox_inches="tight")
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path.name


def _sets(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    return [res["sets"][str(s)] for s in res["seed_sets"]]


def pooled_regression(protocols: Sequence[Dict[str, Any]]) -> Dict[str, List[float]]:
    """Mean, population std and n of ybar per true label over the per-trial rows of several
    protocol summaries (one per seed set)."""
    by: Dict[str, List[float]] = {}
    for d in protocols:
        for r in d["rows"]:
            by.setdefault(str(r["label"]), []).append(r["ybar"])
    return {l: [float(np.mean(v)), float(np.std(v)), len(v)] for l, v in by.items()}


def _pm(reg, l):
    if l not in reg:
        return "-"
    m, s, n = reg[l]
    return f"{m:+.2f} ± {s:.2f} (n={n})"


# ------------------------------------------------------------------------ figures


def figures(res: Dict[str, Any], out: Path) -> Dict[str, str]:
    """The seven PNGs; returns {figure key: file name}."""
    plt = _plt()
    sets = _sets(res)
    first = sets[0]
    figs: Dict[str, str] = {}
    figs["task1_confusion"] = _fig_confusion(plt, first, out)
    figs["task1_fisher"] = _fig_fisher(plt, sets, out)
    figs["task2_outputs"] = _fig_task2_outputs(plt, first, out)
    figs["task2_pls"] = _fig_pls(plt, first, out)
    figs["task3"] = _fig_task3(plt, sets, out)
    figs["fig6a"] = _fig6a(plt, sets, out)
    figs["fig6b"] = _fig6b(plt, sets, out)
    return figs


def _t1_masses(s: Dict[str, Any]) -> List[float]:
    return sorted({float(k.split("_")[1]) for k in s["task1"]["confusion"]}, reverse=True)


def _fig_confusion(plt, s: Dict[str, Any], out: Path) -> str:
    t1 = s["task1"]
    masses = _t1_masses(s)
    fig, axes = plt.subplots(2, len(masses), figsize=(2.7 * len(masses), 6.4), squeeze=False)
    for i, sensing in enumerate(("bending", "camera")):
        for j, m in enumerate(masses):
            ax = axes[i, j]
            c = t1["confusion"].get(f"{sensing}_{m:g}")
            if c is None:
                ax.axis("off")
                continue
            M = np.array(c["matrix"])
            ax.imshow(M, cmap="Blues", vmin=0, vmax=max(M.sum(axis=1).max(), 1))
            for (a, b), v in np.ndenumerate(M):
                ax.text(b, a, str(v), ha="center", va="center", color="white" if v > M.max() / 2 else "black")
            ax.set_xticks(range(len(c["pred"])), [l.replace("coor", "c") for l in c["pred"]])
            ax.set_yticks(range(len(c["true"])), [l.replace("coor", "c") for l in c["true"]])
            pc, pt = PAPER["task1"][sensing].get(int(m), (None, None))
            ax.set_title(f"{sensing} {m:g} g: {c['counts']}\n(paper {pc}/{pt})")
            if j == 0:
                ax.set_ylabel("true")
            if i == 1:
                ax.set_xlabel("decoded")
    fig.suptitle(f"Task I confusion (raw readout, balanced LOO, seed set {s['seed_set']})")
    fig.tight_layout()
    return _save(fig, out / "task1_confusion.png")


def _fig_fisher(plt, sets: Sequence[Dict[str, Any]], out: Path) -> str:
    first = sets[0]
    masses = _t1_masses(first)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    colors = {100.0: "C0", 40.0: "C1", 20.0: "C2"}
    for ax, sensing in zip(axes[:2], ("bending", "camera")):
        for m in masses:
            f = first["task1"]["fisher"].get(f"{sensing}_{m:g}")
            if f:
                ax.plot(f["freqs"], f["J"], color=colors.get(m), label=f"{m:g} g (A={f['A']:.2f})", lw=1.2)
        ax.set_xlabel("f [Hz]")
        ax.set_ylabel("J_m(f)")
        ax.set_yscale("log")
        ax.set_title(f"spectral Fisher ratio, {sensing}, seed set {first['seed_set']}")
        ax.legend(fontsize=8)
    for sensing, mk in (("bending", "o-"), ("camera", "s-")):
        A = np.array([[s["task1"]["fisher"][f"{sensing}_{m:g}"]["A"] for m in masses] for s in sets])
        for row in A:
            axes[2].plot(masses, row, mk[0], color="0.75", ms=3)
        axes[2].errorbar(masses, A.mean(axis=0), yerr=A.std(axis=0, ddof=1) if len(A) > 1 else None,
                         fmt=mk, capsize=3, label=f"{sensing} (mean ± std, {len(A)} seed sets)")
    axes[2].set_xlabel("payload mass [g]")
    axes[2].set_ylabel(f"A_m = area of J over {FISHER_BAND[0]:g}-{FISHER_BAND[1]:g} Hz")
    axes[2].set_title("A_m vs payload mass")
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, out / "task1_fisher.png")


def _fig_task2_outputs(plt, s: Dict[str, Any], out: Path) -> str:
    t2 = s["task2"]
    fig, axes = plt.subplots(3, 2, figsize=(8, 7.5), sharey=True)
    for i, (key, title) in enumerate((("pm2", "C: o = +-2, LOO"), ("pm3", "D: o = +-3, LOO"),
                                      ("interp", "E: train +-3, test +-2 and +-3"))):
        for j, rep in enumerate(("raw", "summary")):
            ax = axes[i, j]
            d = t2[f"{key}_{rep}"]
            rows = d["rows"]
            x = np.arange(len(rows))
            truth = [int(r["label"]) for r in rows]
            ok = [r["predicted"] == r["label"] for r in rows]
            ax.scatter(x, [r["ybar"] for r in rows], c=["C2" if o else "C3" for o in ok], s=22, zorder=3)
            ax.scatter(x, truth, marker="_", s=120, color="k", zorder=2, label="true o")
            for c in (-3, -2, 2, 3):
                ax.axhline(c, color="0.85", lw=0.8, zorder=1)
            ax.set_title(f"{title} - {rep}: {d['counts']}")
            ax.set_xticks([])
            if j == 0:
                ax.set_ylabel("ybar (COM offset o)")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"Task II, seed set {s['seed_set']}: readout output per held-out trial "
                 "(green = decoded right, red = wrong)")
    fig.tight_layout()
    return _save(fig, out / "task2_outputs.png")


def _fig_pls(plt, s: Dict[str, Any], out: Path) -> str:
    pls = s["task2"]["pls"]
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.4))
    y = np.asarray(pls["y"])
    for ax, rep in zip(axes, ("raw", "summary")):
        sc = np.asarray(pls[rep])
        for v, col in zip((-3, -2, 2, 3), ("C0", "C9", "C1", "C3")):
            sel = y == v
            ax.scatter(sc[sel, 0], sc[sel, 1], s=22, color=col, label=f"o = {v:+d}")
        ax.set_xlabel("PLS 1")
        ax.set_ylabel("PLS 2")
        ax.set_title(f"{rep}: separation {pls['separation_' + rep]:.2f} (seed set {s['seed_set']})")
    axes[1].legend(fontsize=7)
    return _save(fig, out / "task2_pls.png")


def _fig_task3(plt, sets: Sequence[Dict[str, Any]], out: Path) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), gridspec_kw={"width_ratios": [2, 1]})
    for k, s in enumerate(sets):
        rows = s["task3"]["summary"]["rows"]
        x = np.arange(1, len(rows) + 1) + 0.12 * (k - (len(sets) - 1) / 2)
        axes[0].plot(x, [r["ybar"] for r in rows], "o", ms=4,
                     label=f"seed set {s['seed_set']}: {s['task3']['summary']['counts']} +4, "
                           f"{s['task3']['summary']['heavy']} > {T.TASK3_HEAVY_Y:g}")
    axes[0].axhline(4, color="k", lw=1, label="true o = +4")
    axes[0].axhline(T.TASK3_HEAVY_Y, color="C3", lw=0.8, ls=":", label=f"heavy side (> +{T.TASK3_HEAVY_Y:g})")
    axes[0].axhline(3, color="0.7", lw=0.8, ls="--", label="training o = +3")
    axes[0].set_xlabel("test trial (o = +4)")
    axes[0].set_ylabel("ybar (summary readout)")
    axes[0].set_title("Task III: train o = +-3, test unseen o = +4")
    axes[0].legend(fontsize=6, ncol=2)
    demos = [s["task3"]["demo"] for s in sets]
    mean = {k: float(np.mean([d[k] for d in demos])) for k in ("static_first", "tilt_first", "static_second",
                                                                 "tilt_second")}
    vals = [PAPER["task3_tilt"][0], mean["static_first"], mean["tilt_first"],
            PAPER["task3_tilt"][1], mean["static_second"], mean["tilt_second"]]
    axes[1].bar(range(6), np.nan_to_num(vals), color=["0.6", "C0", "C1"] * 2)   # NaN: a failed regrasp
    axes[1].set_xticks(range(6), ["paper\n1st", "static\n1st", "demo\n1st", "paper\nregr.", "static\nregr.",
                                  "demo\nregr."], fontsize=7)
    axes[1].set_ylabel("bar tilt [deg]")
    axes[1].set_title(f"tilt (mean of {len(sets)} seed sets)")
    fig.tight_layout()
    return _save(fig, out / "task3.png")


def _fig6a(plt, sets: Sequence[Dict[str, Any]], out: Path) -> str:
    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    n = len(sets)
    for k, s in enumerate(sets):
        reg = s["fig6a"]["summary"]["regression"]
        labs = [l for l in ("-2", "+2") if l in reg]
        ax.errorbar([int(l) + 0.08 * (k - (n - 1) / 2) for l in labs], [reg[l][0] for l in labs],
                    yerr=[reg[l][1] for l in labs], fmt="o", capsize=3, ms=4,
                    label=f"seed set {s['seed_set']} ({s['fig6a']['summary']['exact_cell_counts']} exact)")
    ax.errorbar([-2.5, 2.5], [PAPER["fig6a"]["-2"][0], PAPER["fig6a"]["+2"][0]],
                yerr=[PAPER["fig6a"]["-2"][1], PAPER["fig6a"]["+2"][1]], fmt="s", capsize=4, color="k",
                label="paper (55 % exact cell)")
    ax.plot([-3.5, 3.5], [-3.5, 3.5], color="0.8", lw=0.8)
    ax.set_xlabel("true o")
    ax.set_ylabel("predicted o (mean ± std)")
    ax.set_title("Fig. 6A (summary): train o = -3, -1, +1, +3, test +-2")
    ax.legend(fontsize=6)
    return _save(fig, out / "fig6a.png")


def _fig6b(plt, sets: Sequence[Dict[str, Any]], out: Path) -> str:
    fig, ax = plt.subplots(figsize=(5.8, 3.6))
    for k, name in enumerate(sets[0]["fig6b"]["curves"]):
        W = [r[0] for r in sets[0]["fig6b"]["curves"][name]]
        A = 100 * np.array([[c / t for _w, c, t in s["fig6b"]["curves"][name]] for s in sets])
        for row in A:
            ax.plot(W, row, color=f"C{k}", lw=0.5, alpha=0.35)
        ax.errorbar(W, A.mean(axis=0), yerr=A.std(axis=0, ddof=1) if len(A) > 1 else None, fmt="o-",
                    color=f"C{k}", capsize=3, label=f"{name} (mean ± std)")
    ax.axvline(PAPER["fig6b_best_window_s"], color="k", ls="--", lw=0.8, label="paper's best window (3 s)")
    ax.axvspan(*T.FIG6B_BEST_RANGE, color="0.92", zorder=0)
    ax.set_xlabel("ringdown window length [s]")
    ax.set_ylabel("accuracy [%]")
    ax.set_title(f"Fig. 6B: accuracy vs window length ({len(sets)} seed sets, thin: each)")
    ax.legend(fontsize=6)
    return _save(fig, out / "fig6b.png")


# ------------------------------------------------------------------------ README


def write_readme(res: Dict[str, Any], figs: Dict[str, str], datasets, out: Path, meta: Dict[str, Any],
                 log_lines: List[str]) -> None:
    """``out/README.md``: summary table, the experiments, findings, datasets and the run log."""
    sets = _sets(res)
    n = len(sets)
    L: List[str] = []
    w = L.append
    bag_sets = [s for s in res["seed_sets"] if res["sources"][str(s)] == "bags"]
    w("# Shake to Learn: the paper's experiments on the simulated rig\n")
    w(f"Generated by `{meta['command']}` in **{meta['wall_s']:.0f} s** wall time ({meta['machine']})"
      + (" (**--quick**: few trials, numbers are only a smoke test)" if meta["quick"] else "") + ".\n")
    w(f"**Tuning seeds: {T.TUNING_SEEDS_TEXT}; evaluation seed sets: {_ranges(res['seed_sets'])}.** "
      f"A seed set s generates every dataset of this report once, with dataset seed "
      f"{T.SEED_SET_STRIDE} * s + k (k fixed per dataset, listed under Datasets), so no two datasets share a "
      "seed and none was used to tune the simulator. Every row below is the mean ± std (sample std, ddof 1) "
      "over the seed sets, judged on the mean; the per-seed-set values are in brackets, in seed-set order."
      + (f" **Only {n} seed set(s): the marks are indicative, a result on fewer than five seed sets is not a "
         "result.**" if n < 5 else "") + "\n")
    w("## Summary: the target table (issue 10)\n")
    rows = [RowResult(**r) for r in res["rows"]]
    L.extend(summary_table(rows))
    w("")
    w(f"**{sum(r.met for r in rows)} of {len(rows)} rows met.**\n")
    w(f"How the datasets were made: seed set(s) {_ranges(bag_sets) or 'none'} through rosbag2 MCAP bags written "
      "by the simulated rig's own tool (`generate_bag`, the code of `s2l-sim generate`) and read back through "
      "`s2l_inference.offline.bag_trials` (the path recorded data takes); the other seed sets with the same "
      "simulator (`BatchSimulator`) cut in memory by the same window rules (`offline/paper_data.py`, identical "
      "trials - a test compares both paths). Readout, protocols and analyses are `s2l_inference.core`. The live "
      "demo is the step-wise simulator (`RigSim`) running grasp - shake - infer - regrasp; the tilt row is the "
      "static equilibrium (`s2l_drivers.sim.physics.static_tilt_deg`) of that regrasp. The simulator's "
      "parameters are calibrated by `s2l-sim calibrate` on the tuning seeds only; s2l-paper tunes nothing: the "
      "numbers are what the simulated rig gives on the evaluation seed sets. Windows: 3 s from SHAKE_END unless "
      "stated. Std values inside one dataset (ybar) are population std (ddof 0). All numbers are also in "
      "`results.json`.\n")

    _section_task1(w, res, sets, figs)
    _section_task2(w, sets, figs)
    _section_task3(w, sets, figs)
    _section_fig6a(w, sets, figs)
    _section_fig6b(w, sets, figs)

    w("## Findings (simulation vs paper)\n")
    for line in res.get("findings", []):
        w(f"- {line}")
    w("")
    _section_datasets(w, datasets)
    w("## Run\n")
    w(f"```\n{meta['command']}\n```\n")
    w(f"Wall time {meta['wall_s']:.1f} s (target <= 600 s); simulation (+ bag writing for the bag seed sets) "
      f"{sum(d.seconds for d in datasets):.1f} s of it. Library {__version__}, Python {platform.python_version()}, "
      f"{meta['machine']}. Progress is shown on stderr while it runs (a tqdm bar per dataset, then these lines):\n")
    w("```")
    L.extend(log_lines)
    w("```")
    (out / "README.md").write_text("\n".join(L) + "\n")


def _ranges(seed_sets: Sequence[int]) -> str:
    s = sorted(seed_sets)
    if not s:
        return ""
    if s == list(range(s[0], s[-1] + 1)) and len(s) > 2:
        return f"{s[0]}..{s[-1]}"
    return ", ".join(map(str, s))


def _section_task1(w, res, sets, figs) -> None:
    w("## Task I: orientation of the COM (cross container, balanced LOO)\n")
    w("Raw readout as in the paper (dynamic summary for comparison); nearest-target decoding over c1..c4. "
      "One dataset per seed set, mass and sensing.\n")
    w("| sensing | payload | paper | sim raw (mean ± std) | diff | sim raw per seed set | sim summary (mean ± std) |")
    w("|---|---|---|---|---|---|---|")
    for r0 in sets[0]["task1"]["rows"]:
        sens, m = r0["sensing"], r0["mass_g"]
        per = [next(r for r in s["task1"]["rows"] if r["sensing"] == sens and r["mass_g"] == m) for s in sets]
        raw, summ, total = [r["raw"] for r in per], [r["summary"] for r in per], r0["total"]
        pc, pt = r0["paper"]
        diff = 100 * (np.mean(raw) / total - pc / pt)
        w(f"| {sens} | {m:g} g | {pc}/{pt} | {fmt_pm(raw)}/{total} | {diff:+.1f} pp | {' '.join(map(str, raw))} | "
          f"{fmt_pm(summ)}/{total} |")
    w("")
    w(f"![Task I confusion]({figs['task1_confusion']})\n")
    row = next(r for r in res["rows"] if r["key"] == "task1_am")["values"]
    masses = list(row["mean"]["bending"])
    w(f"Spectral Fisher ratio J_m(f) (log(1 + |FFT|) of each channel over the 3 s window, the core's "
      f"`spectral_fisher_ratio`) and A_m = its area over {FISHER_BAND[0]:g}-{FISHER_BAND[1]:g} Hz (up to the "
      "camera's Nyquist frequency, so both sensings use the same band), mean ± std over the seed sets:\n")
    w("| sensing | " + " | ".join(f"A_m {m} g" for m in masses) + " | mean falls with the mass | seed sets where it falls |")
    w("|---|" + "---|" * (len(masses) + 2))
    for sensing in row["mean"]:
        per = row["per_seed"][sensing]
        w(f"| {sensing} | " + " | ".join(fmt_pm([d[m] for d in per], 2) for m in masses)
          + f" | {'yes' if row['mean_falls'][sensing] else 'NO'} | {sum(row['falls_per_seed'][sensing])}/{len(per)} |")
    w("")
    w(f"![J_m(f) and A_m]({figs['task1_fisher']})\n")


def _section_task2(w, sets, figs) -> None:
    w(f"## Task II: position of the COM (bar, {BAR_MASS_G:g} g)\n")
    w("The paper gives no counts for Task II, only that the raw readout gets the side (sign) right but the "
      "position widely dispersed, and the dynamic summary is substantially more accurate. Decoding over "
      "['-3', '-2', '+2', '+3']. ybar is pooled over the seed sets' held-out trials.\n")
    w("| experiment | representation | correct (mean ± std) | per seed set | sign correct (mean) | ybar at -3 | ybar at -2 | ybar at +2 | ybar at +3 |")
    w("|---|---|---|---|---|---|---|---|---|")
    names = {"pm2": "C: o = +-2, LOO", "pm3": "D: o = +-3, LOO", "interp": "E: train +-3, test +-2/+-3"}
    for key in ("pm2", "pm3", "interp"):
        for rep in ("raw", "summary"):
            ds = [s["task2"][f"{key}_{rep}"] for s in sets]
            reg = pooled_regression(ds)
            total = ds[0]["total"]
            w(f"| {names[key]} ({total} trials) | {rep} | {fmt_pm([d['correct'] for d in ds])}/{total} | "
              f"{' '.join(str(d['correct']) for d in ds)} | {np.mean([d['sign_correct'] for d in ds]):.1f}/{total} | "
              + " | ".join(_pm(reg, l) for l in ("-3", "-2", "+2", "+3")) + " |")
    w("")
    w(f"![Task II outputs]({figs['task2_outputs']})\n")
    sep_r = [s["task2"]["pls"]["separation_raw"] for s in sets]
    sep_s = [s["task2"]["pls"]["separation_summary"] for s in sets]
    w(f"PLS (core `pls_raw` on vec(X), `pls_summary` on xi; all {len(sets[0]['task2']['pls']['y'])} trials of a "
      f"seed set): cluster separation (between/within scatter of the two scores) raw **{fmt_pm(sep_r, 2)}**, "
      f"summary **{fmt_pm(sep_s, 2)}**; summary better in {sum(a > b for a, b in zip(sep_s, sep_r))}/{len(sets)} "
      "seed sets (paper: raw broad and overlapping, summary compact and better separated).\n")
    w(f"![PLS]({figs['task2_pls']})\n")


def _section_task3(w, sets, figs) -> None:
    w(f"## Task III: train on o = +-3, test the unseen o = +4 (bar, {BAR_MASS_G:g} g)\n")
    w(f"Decoding over all nine cells -4..+4 (the output must extrapolate beyond the training offsets). "
      f"Heavy side = ybar > +{T.TASK3_HEAVY_Y:g}, the class the regrasp's 2-cell move serves.\n")
    w("| representation | decoded +4 (mean ± std) | per seed set | heavy side (mean) | per seed set | "
      "mean ybar(+4) over seed sets | ybar(+4) pooled | decoded as (all seed sets) |")
    w("|---|---|---|---|---|---|---|---|")
    for rep in ("summary", "raw"):
        ds = [s["task3"][rep] for s in sets]
        dec: Dict[str, int] = {}
        for d in ds:
            for k, v in d["decoded_as"].items():
                dec[k] = dec.get(k, 0) + v
        total = ds[0]["total"]
        w(f"| {rep} | {fmt_pm([d['correct'] for d in ds])}/{total} | {' '.join(str(d['correct']) for d in ds)} | "
          f"{fmt_pm([d['heavy'] for d in ds])}/{total} | {' '.join(str(d['heavy']) for d in ds)} | "
          f"{fmt_pm([d['regression']['+4'][0] for d in ds], 2)} | {_pm(pooled_regression(ds), '+4')} | "
          f"{', '.join(f'{k}: {v}' for k, v in sorted(dec.items()))} |")
    w("")
    w("Live demo per seed set (`RigSim`, its own seed): 60 g at o = +4, grasp at the bar's centre, shake, the "
      "seed set's summary readout (trained on its o = +-3 set) infers ybar, release, regrasp `regrasp_cells` "
      "toward it. The tilt row of the summary uses the static equilibrium (batch) of the nominal rig for that "
      "regrasp; the step-wise demo's settled tilt (which includes the grasp's variability) is the extra line.\n")
    w("| seed set | demo seed | ybar | decoded | regrasp | o after | static tilt 1st | static tilt after | "
      "step-wise tilt 1st | step-wise tilt after |")
    w("|---|---|---|---|---|---|---|---|---|---|")
    p1, p2 = PAPER["task3_tilt"]
    w(f"| paper | | | | | +2 | {p1:.2f} deg | {p2:.2f} deg | {p1:.2f} deg | {p2:.2f} deg |")
    for s in sets:
        d = s["task3"]["demo"]
        w(f"| {s['seed_set']} | {d['seed']} | {d['ybar']:+.2f} | {d['decoded']} | {d['regrasp_cells']:+g} | "
          f"{d['label_after']} | {d['static_first']:.2f} deg | {d['static_second']:.2f} deg | "
          f"{d['tilt_first']:.2f} deg | {d['tilt_second']:.2f} deg |")
    demos = [s["task3"]["demo"] for s in sets]
    w(f"| mean ± std | | {fmt_pm([d['ybar'] for d in demos], 2)} | | | | "
      f"{fmt_pm([d['static_first'] for d in demos], 2)} | {fmt_pm([d['static_second'] for d in demos], 2)} | "
      f"{fmt_pm([d['tilt_first'] for d in demos], 2)} | {fmt_pm([d['tilt_second'] for d in demos], 2)} |")
    w("")
    w(f"![Task III]({figs['task3']})\n")


def _section_fig6a(w, sets, figs) -> None:
    w("## Figure 6A: regression, train o = -3, -1, +1, +3, test o = +-2\n")
    w("Exact-cell accuracy: the output rounded to the nearest of the seven cells -3..+3 (chance 14.3 %). "
      "sigma = the larger of the two test positions' output std (population) in a seed set.\n")
    w("| | exact cell (mean ± std) | per seed set | sigma (mean ± std) | predicted at -2 (pooled) | predicted at +2 (pooled) |")
    w("|---|---|---|---|---|---|")
    w(f"| paper (summary, 40 trials) | 55 % | | 0.16-0.22 | {PAPER['fig6a']['-2'][0]:+.2f} ± {PAPER['fig6a']['-2'][1]:.2f} | "
      f"{PAPER['fig6a']['+2'][0]:+.2f} ± {PAPER['fig6a']['+2'][1]:.2f} |")
    for rep in ("summary", "raw"):
        ds = [s["fig6a"][rep] for s in sets]
        reg = pooled_regression(ds)
        w(f"| sim {rep} | {fmt_pm([100 * d['exact_cell'] for d in ds], 0, ' %')} | "
          f"{' '.join(d['exact_cell_counts'] for d in ds)} | {fmt_pm([d['sigma'] for d in ds], 2)} | "
          f"{_pm(reg, '-2')} | {_pm(reg, '+2')} |")
    w("")
    w(f"![Fig. 6A]({figs['fig6a']})\n")


def _section_fig6b(w, sets, figs) -> None:
    f6b = sets[0]["fig6b"]
    w("## Figure 6B: accuracy vs ringdown window length\n")
    w("Datasets recorded with a longer ringdown (see Datasets) so windows beyond 3 s fit; every window "
      "starts at SHAKE_END. Paper: 3 s was best, shorter windows miss dynamics, longer ones add decayed "
      "signal. Accuracy in % (mean ± std over the seed sets); best = the shortest window of the maximum.\n")
    w("| curve | " + " | ".join(f"{x:g} s" for x in f6b["windows"]) + " | best (mean curve) | best per seed set |")
    w("|---|" + "---|" * (len(f6b["windows"]) + 2))
    for name in f6b["curves"]:
        A = np.array([[c / t for _w, c, t in s["fig6b"]["curves"][name]] for s in sets])
        v = T.window_curve_verdict(f6b["windows"], A.mean(axis=0))
        per = [T.window_curve_verdict(f6b["windows"], a)["best_window_s"] for a in A]
        w(f"| {name} | " + " | ".join(fmt_pm(100 * A[:, j], 0) for j in range(A.shape[1]))
          + f" | {v['best_window_s']:g} s | {' '.join(f'{b:g}' for b in per)} s |")
    w("")
    w(f"![Fig. 6B]({figs['fig6b']})\n")


def _section_datasets(w, datasets) -> None:
    w("## Datasets (seed and parameters)\n")
    w("All on the default simulated rig (`SimParams.default(arm)`, `s2l-sim params`); the only changes are the "
      "timing overrides listed. `datasets/<name>.yaml` is each dataset's `sim_params.yaml` (for the bag seed "
      "sets the bag's own, for the others the same content): the seed, the trial table and the complete "
      "parameter set. Trial order interleaved (repetition r of every position, then r + 1). Dataset seed = "
      f"{T.SEED_SET_STRIDE} * seed set + k: "
      + ", ".join(f"{k} k={v}" for k, v in T.DATASET_SLOTS.items()) + " (task3_demo: the live demo's RigSim seed).\n")
    w("| dataset | seed set | source | purpose | arm | container | payload | positions | trials/pos | trials | seed | sensors | overrides | generated in | bag size |")
    w("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for ds in datasets:
        pos = " ".join(ds.positions) if ds.positions else "coor1..coor4"
        ov = ", ".join(f"timing.{k}={v:g}" for k, v in ds.timing.items()) or "-"
        size = f"{ds.size_mb:.1f} MB" if ds.source == "bags" else "-"
        w(f"| [{ds.name}](datasets/{ds.name}.yaml) | {ds.seed_set} | {ds.source} | {ds.purpose} | {ds.arm} | "
          f"{ds.container} | {', '.join(f'{m:g}' for m in ds.masses_g)} g | {pos} | {ds.trials_per_position} | "
          f"{ds.n_trials} | {ds.seed} | {', '.join(ds.sensors)} | {ov} | {ds.seconds:.1f} s | {size} |")
    w("")


__all__ = ["figures", "write_readme", "pooled_regression"]

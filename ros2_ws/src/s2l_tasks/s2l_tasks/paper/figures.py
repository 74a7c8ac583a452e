"""The figures of ``s2l-paper`` (PNG, matplotlib's Agg backend) from the report's results.

Figures show the first seed set where a figure is one dataset (confusion, per-trial outputs,
PLS) and all seed sets where a figure is a curve or a statistic (A_m, Task III outputs,
Fig. 6A/6B).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .experiments import FISHER_BAND_HZ as FISHER_BAND, seed_set_results
from .targets import FIG6B_BEST_RANGE, PAPER, TASK3_HEAVY_Y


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


def figures(res: dict[str, Any], out: Path) -> dict[str, str]:
    """The nine PNGs; returns {figure key: file name}."""
    plt = _plt()
    sets = seed_set_results(res)
    first = sets[0]
    figs: dict[str, str] = {}
    figs["task1_confusion"] = _fig_confusion(plt, first, out)
    figs["task1_fisher"] = _fig_fisher(plt, sets, out)
    figs["task2_outputs"] = _fig_task2_outputs(plt, first, out)
    figs["task2_pls"] = _fig_pls(plt, first, out)
    figs["task3"] = _fig_task3(plt, sets, out)
    figs["fig6a"] = _fig6a(plt, sets, out)
    figs["fig6b"] = _fig6b(plt, sets, out)
    figs["coverage"] = _fig_coverage(plt, sets, out)
    figs["anytime"] = _fig_anytime(plt, sets, out)
    if "reshake" in sets[0].get("beyond", {}):
        figs["reshake"] = _fig_reshake(plt, sets, out)
    if "fusion" in sets[0]:
        figs["fusion"] = _fig_fusion(plt, sets, out)
    if "drift" in sets[0]:
        figs["drift"] = _fig_drift(plt, sets, out)
    return figs


def _t1_masses(s: dict[str, Any]) -> list[float]:
    return sorted({float(k.split("_")[1]) for k in s["task1"]["confusion"]}, reverse=True)


def _fig_confusion(plt, s: dict[str, Any], out: Path) -> str:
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


def _fig_fisher(plt, sets: Sequence[dict[str, Any]], out: Path) -> str:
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


def _fig_task2_outputs(plt, s: dict[str, Any], out: Path) -> str:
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


def _fig_pls(plt, s: dict[str, Any], out: Path) -> str:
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


def _fig_task3(plt, sets: Sequence[dict[str, Any]], out: Path) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), gridspec_kw={"width_ratios": [2, 1]})
    for k, s in enumerate(sets):
        rows = s["task3"]["summary"]["rows"]
        x = np.arange(1, len(rows) + 1) + 0.12 * (k - (len(sets) - 1) / 2)
        axes[0].plot(x, [r["ybar"] for r in rows], "o", ms=4,
                     label=f"seed set {s['seed_set']}: {s['task3']['summary']['counts']} +4, "
                           f"{s['task3']['summary']['heavy']} > {TASK3_HEAVY_Y:g}")
    axes[0].axhline(4, color="k", lw=1, label="true o = +4")
    axes[0].axhline(TASK3_HEAVY_Y, color="C3", lw=0.8, ls=":", label=f"heavy side (> +{TASK3_HEAVY_Y:g})")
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


def _fig6a(plt, sets: Sequence[dict[str, Any]], out: Path) -> str:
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


def _fig6b(plt, sets: Sequence[dict[str, Any]], out: Path) -> str:
    fig, ax = plt.subplots(figsize=(5.8, 3.6))
    for k, name in enumerate(sets[0]["fig6b"]["curves"]):
        W = [r[0] for r in sets[0]["fig6b"]["curves"][name]]
        A = 100 * np.array([[c / t for _w, c, t in s["fig6b"]["curves"][name]] for s in sets])
        for row in A:
            ax.plot(W, row, color=f"C{k}", lw=0.5, alpha=0.35)
        ax.errorbar(W, A.mean(axis=0), yerr=A.std(axis=0, ddof=1) if len(A) > 1 else None, fmt="o-",
                    color=f"C{k}", capsize=3, label=f"{name} (mean ± std)")
    ax.axvline(PAPER["fig6b_best_window_s"], color="k", ls="--", lw=0.8, label="paper's best window (3 s)")
    ax.axvspan(*FIG6B_BEST_RANGE, color="0.92", zorder=0)
    ax.set_xlabel("ringdown window length [s]")
    ax.set_ylabel("accuracy [%]")
    ax.set_title(f"Fig. 6B: accuracy vs window length ({len(sets)} seed sets, thin: each)")
    ax.legend(fontsize=6)
    return _save(fig, out / "fig6b.png")


def _fig_coverage(plt, sets: Sequence[dict[str, Any]], out: Path) -> str:
    """Beyond the paper: empirical coverage of the conformal prediction sets against the level."""
    fig, ax = plt.subplots(figsize=(5.8, 3.8))
    cases = list(sets[0]["beyond"]["coverage"])
    for k, name in enumerate(cases):
        lv = sets[0]["beyond"]["coverage"][name]["levels"]
        C = 100 * np.array([s["beyond"]["coverage"][name]["coverage"] for s in sets])
        ax.errorbar(100 * np.array(lv), C.mean(axis=0), yerr=C.std(axis=0, ddof=1) if len(C) > 1 else None,
                    fmt="o-" if "task1" in name else "s--", color=f"C{k % 10}", capsize=2, ms=3, lw=0.8,
                    label=name.replace("task1_", "Task I ").replace("_", " "))
    ax.plot([45, 100], [45, 100], color="k", lw=0.8, label="coverage = level")
    ax.axhspan(85, 95, xmin=0, xmax=1, color="0.92", zorder=0)
    ax.set_xlabel("level of the prediction sets [%]")
    ax.set_ylabel("empirical coverage on new trials [%]")
    ax.set_title(f"Conformal coverage vs level ({len(sets)} seed sets, mean ± std; grey: 85-95 %)")
    ax.legend(fontsize=5.5, ncol=2)
    return _save(fig, out / "coverage.png")


def _fig_anytime(plt, sets: Sequence[dict[str, Any]], out: Path) -> str:
    """Beyond the paper: accuracy against the decision time, anytime decoding vs fixed windows."""
    fig, ax = plt.subplots(figsize=(5.8, 3.8))
    for k, task in enumerate(sets[0]["beyond"]["anytime"]):
        rows = [s["beyond"]["anytime"][task] for s in sets]
        W = rows[0]["windows"]
        fixed = 100 * np.array([r["rung_accuracy"] for r in rows]).mean(axis=0)
        ax.plot(W, fixed, "o--", color=f"C{k}", ms=3, lw=0.8, label=f"{task}: fixed window of that length")
        acc = 100 * np.array([[p["accuracy"] for p in r["sweep"]] for r in rows]).mean(axis=0)
        med = np.array([[p["median_decision_s"] for p in r["sweep"]] for r in rows]).mean(axis=0)
        ax.plot(med, acc, "s-", color=f"C{k}", ms=4, lw=1.2, label=f"{task}: anytime (thresholds)")
        for thr, x, y in zip([p["threshold"] for p in rows[0]["sweep"]], med, acc):
            ax.annotate(f"{thr:g}", (x, y), fontsize=5, xytext=(2, 2), textcoords="offset points")
    ax.set_xlabel("decision time after SHAKE_END [s] (anytime: median over trials)")
    ax.set_ylabel("accuracy [%]")
    ax.set_title(f"Anytime decoding vs fixed windows ({len(sets)} seed sets, mean)")
    ax.legend(fontsize=6)
    return _save(fig, out / "anytime.png")


def _fig_reshake(plt, sets: Sequence[dict[str, Any]], out: Path) -> str:
    """Beyond the paper: accuracy against the mean number of shakes, re-shaking when unsure."""
    cases = list(sets[0]["beyond"]["reshake"])
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.6), squeeze=False)
    for ax, case in zip(axes[0], cases):
        rows = [s["beyond"]["reshake"][case] for s in sets]
        single = 100 * np.mean([r["single_accuracy"] for r in rows])
        ax.axhline(single, color="k", lw=0.8, ls=":", label=f"single shot {single:.0f} %")
        for k, (mode, style) in enumerate((("regrasp", "o-"), ("same grasp", "s--"))):
            acc = 100 * np.array([[p["accuracy"] for p in r["modes"][mode]["sweep"]] for r in rows]).mean(axis=0)
            n = np.array([[p["mean_shakes"] for p in r["modes"][mode]["sweep"]] for r in rows]).mean(axis=0)
            ax.plot(n, acc, style, color=f"C{k}", ms=4, lw=1.1, label=f"{mode}: stop at conf >= 1 - error rate")
            for er, x, y in zip([p["error_rate"] for p in rows[0]["modes"][mode]["sweep"]], n, acc):
                ax.annotate(f"{er:g}", (x, y), fontsize=5, xytext=(2, 2), textcoords="offset points")
            allk = 100 * np.mean([r["modes"][mode]["all_shakes_accuracy"] for r in rows])
            ax.plot([rows[0]["max_shakes"]], [allk], "*", color=f"C{k}", ms=8)
            short = [r["modes"][mode]["short"] for r in rows]
            ax.plot([np.mean([p["mean_shakes"] for p in short])], [100 * np.mean([p["accuracy"] for p in short])],
                    "D", color=f"C{k}", ms=5, mfc="none")
        ax.set_xlabel("mean shakes per decision")
        ax.set_ylabel("accuracy [%]")
        ax.set_title(case.replace("task1_", "Task I ").replace("_", " ") + " g" * case.startswith("task1"), fontsize=8)
        ax.legend(fontsize=5.5)
    fig.suptitle(f"Re-shake when unsure ({len(sets)} seed sets, mean; labels: error rate; *: every shake fused; "
                 "open diamond: at most 2 shakes)",
                 fontsize=8)
    return _save(fig, out / "reshake.png")


def _fig_fusion(plt, sets: Sequence[dict[str, Any]], out: Path) -> str:
    """Beyond the paper: accuracy of each sensing alone and fused, per case and representation."""
    from .beyond_fusion import SENSINGS
    groups = [(case, rep) for case in sets[0]["fusion"] for rep in sets[0]["fusion"][case][SENSINGS[0]]]
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    x = np.arange(len(groups))
    for k, s in enumerate(SENSINGS):
        acc = np.array([[100 * r["fusion"][c][s][rep]["correct"] / r["fusion"][c][s][rep]["total"] for r in sets]
                        for c, rep in groups])
        ax.bar(x + (k - 1) * 0.27, acc.mean(axis=1), 0.27, yerr=acc.std(axis=1, ddof=1) if len(sets) > 1 else None,
               capsize=2, color=f"C{k}", label=s)
    ax.set_xticks(x, [f"{c.replace('_', ' ')}\n{rep}" for c, rep in groups], fontsize=6)
    ax.set_ylabel("accuracy [%]")
    ax.set_ylim(0, 105)
    ax.set_title(f"Fused sensing vs each alone ({len(sets)} seed sets, mean ± std)", fontsize=8)
    ax.legend(fontsize=6)
    return _save(fig, out / "fusion.png")


def _fig_drift(plt, sets: Sequence[dict[str, Any]], out: Path) -> str:
    """Beyond the paper: accuracy over simulated hours of use, frozen vs updated vs refitted."""
    tasks = list(sets[0]["drift"])
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.4 * len(tasks), 3.6), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        r0 = sets[0]["drift"][task]
        for k, name in enumerate(r0["curves"]):
            A = 100 * np.array([s["drift"][task]["curves"][name] for s in sets])
            fmt = {"frozen": "--", "full refit": ":"}.get(name, "o-")
            color = "k" if name in ("frozen", "full refit") else f"C{k}"
            ax.plot(r0["hours"], A.mean(axis=0), fmt, ms=3, lw=1.0, color=color, label=name)
        ax.set_xlabel("hours of use (simulated)")
        ax.set_ylabel("accuracy [%]")
        ax.set_title(task.replace("_", " "), fontsize=8)
        ax.legend(fontsize=5.5)
    fig.suptitle(f"A readout on a drifting rig ({len(sets)} seed sets, mean)", fontsize=8)
    return _save(fig, out / "drift.png")


__all__ = ["figures"]

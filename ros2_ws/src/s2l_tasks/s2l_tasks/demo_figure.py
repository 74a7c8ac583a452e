"""The demo's figure: the recorded ringdown of the trial and the readout's decision, from the bag."""
from __future__ import annotations

import math
import pathlib

import numpy as np

from s2l_common.contract import NS_PER_S, stamp_to_ns


def _t(stamp) -> float:
    return stamp_to_ns(stamp) / NS_PER_S


def ringdown_figure(bag: pathlib.Path, trial_id: str, png: pathlib.Path, truth_label: str = "") -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from s2l_common.bags import read_messages

    blocks, events, estimate = [], {}, None
    for topic, _, _, msg in read_messages(bag, ["/s2l/bending/raw", "/s2l/trial/events", "/s2l/com/estimate"]):
        if topic == "/s2l/bending/raw":
            blocks.append(msg)
        elif topic == "/s2l/trial/events" and msg.trial_id == trial_id:
            events[int(msg.kind)] = _t(msg.header.stamp)
        elif topic == "/s2l/com/estimate" and msg.trial_id == trial_id:
            estimate = msg
    if not blocks or 1 not in events:
        raise ValueError(f"{bag} holds no bending data or no SHAKE_END for trial {trial_id}")
    rate = blocks[0].sample_rate_hz
    names = list(blocks[0].channel_names)
    data = np.concatenate([np.asarray(b.data, np.float32).reshape(b.num_samples, len(names)) for b in blocks])
    t = np.concatenate([_t(b.header.stamp) + np.arange(b.num_samples) / rate for b in blocks])
    shake_start, shake_end = events.get(0, events[1] - 0.2), events[1]
    window_end = events.get(2, shake_end + 3.0)
    sel = (t >= shake_start - 0.5) & (t <= window_end + 0.3)
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(9, 6.5), gridspec_kw={"height_ratios": [3, 1.2]})
    ts = t[sel] - shake_end
    x = data[sel] - data[sel][: max(1, int(0.3 * rate))].mean(axis=0)
    for c in range(x.shape[1]):
        ax.plot(ts, x[:, c], lw=0.6, label=names[c] if c < 12 else None)
    w = window_end - shake_end
    ax.axvspan(shake_start - shake_end, 0, color="tab:red", alpha=0.12, label="shake")
    ax.axvspan(0, 0.35 * w, color="tab:green", alpha=0.08, label="early 35 %")
    ax.axvspan(0.65 * w, w, color="tab:blue", alpha=0.08, label="late 35 %")
    ax.set_xlabel("time since SHAKE_END [s]")
    ax.set_ylabel("gauge voltage change [V]")
    ax.set_title(f"trial {trial_id}: ringdown window ({w:g} s) recorded on /s2l/bending/raw")
    ax.legend(fontsize=6, ncol=5, loc="upper right")
    if estimate is not None and estimate.target_labels:
        labels = list(estimate.target_labels)
        cells = [float(lbl) if lbl.lstrip("+-").isdigit() else i for i, lbl in enumerate(labels)]
        bx.scatter(cells, np.zeros(len(cells)), marker="|", s=400, color="gray")
        for c, lbl in zip(cells, labels):
            bx.annotate(lbl, (c, 0), textcoords="offset points", xytext=(0, 12), ha="center", fontsize=8)
        y = estimate.offset if not math.isnan(estimate.offset) else cells[labels.index(estimate.label)]
        bx.scatter([y], [0], s=120, color="tab:red", zorder=3, label=f"readout ȳ = {y:+.2f}")
        if truth_label in labels:
            bx.scatter([cells[labels.index(truth_label)]], [0], s=200, facecolors="none", edgecolors="k",
                       label=f"hidden payload {truth_label}")
        bx.set_title(f"decision: {estimate.label} (margin {estimate.margin:.2f}, {estimate.representation} readout, "
                     f"{estimate.compute_ms:.2f} ms)", fontsize=10)
        bx.legend(fontsize=8, loc="lower right")
    bx.set_yticks([])
    bx.set_xlabel("COM offset from the grasp point [cells]")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png

"""The Foxglove layout of the live view and of recordings (foxglove-sdk's ``foxglove.layouts``).

The shipped file, ``docs/foxglove/s2l_layout.json``, is this module's output for the simulated
rig's (and the readout's) gauge names ``gauge_m1_a`` .. ``gauge_m4_c``; a test keeps it so. For
other channel names (the rig's DAQ names ``ai0`` .. ``ai11``) write your own:

    scripts/s2l-run python -m s2l_tasks.viz_layout --channels ai0:11 --out my_layout.json

Tabs: "Gauges" (one plot per module of the channels' series, /s2l/bending/ch/<channel>.data),
"Camera" (the image with the tracked markers drawn over it), "Trial" (the sequencer's state over
time, the decision — ȳ against the candidate targets' cells with each distance — and the estimate
and diagnostics). Every panel reads a topic the live view serves; on a recording, the ROS topics
(/s2l/task/state, /s2l/com/estimate, /s2l/camera/image_raw, /diagnostics) read the same and the
gauge plots read the per-channel topics of ``s2l-bag export``.
"""
from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import Path

from .bag_export import channel_topic
from .viz import DECISION_TOPIC, DEFAULT_CHANNELS, MARKER_POINTS_TOPIC, channel_names


def _groups(channels: Sequence[str]) -> list[tuple[str, list[str]]]:
    """Channels grouped for one plot each: by module (``gauge_m2_*`` -> "module 2"), else in threes."""
    groups: dict[str, list[str]] = {}
    for c in channels:
        m = re.match(r"^gauge_m(\d+)_", c)
        key = f"module {m.group(1)}" if m else None
        if key is None:
            k = list(channels).index(c) // 3
            key = f"{channels[3 * k]} .. {channels[min(3 * k + 2, len(channels) - 1)]}"
        groups.setdefault(key, []).append(c)
    return list(groups.items())


def build_layout(channels: Sequence[str] = DEFAULT_CHANNELS):
    """The layout for these gauge channel names.

    Returns:
        A ``foxglove.layouts.Layout``.
    """
    import foxglove.layouts as fl

    plots = [fl.SplitItem(content=fl.PlotPanel(title=f"gauges, {name} [V]", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{channel_topic('bending', c)}.data", label=c) for c in group],
        time_window_mode="sliding", following_view_width=8.0, show_legend=True, legend_display="top",
        y_axis_label="V"))) for name, group in _groups(channels)]
    gauges = fl.SplitContainer(direction="column", items=plots)
    camera = fl.ImagePanel(title="camera with the tracked markers", config=fl.ImageConfig(image_mode=fl.ImageModeConfig(
        image_topic="/s2l/camera/image_raw",
        annotations={MARKER_POINTS_TOPIC: fl.ImageAnnotationSettings(visible=True)})))
    states = fl.StateTransitionsPanel(title="sequencer state", config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value="/s2l/task/state.state", label="state")],
        time_window_mode="sliding", x_axis_range=60.0, show_points=True))
    decision = fl.PlotPanel(title="decision: distance of ybar to each target cell (ybar on the axis)",
                            config=fl.PlotConfig(
        x_axis_val="currentCustom", x_axis_label="target cell (bar offset; cross: coor index)",
        y_axis_label="distance", show_legend=True, legend_display="top", paths=[
            fl.PlotSeries(value=f"{DECISION_TOPIC}.targets[:].distance",
                          x_value_path=f"{DECISION_TOPIC}.targets[:].cell",
                          label="distance to target", show_line=True),
            fl.PlotSeries(value=f"{DECISION_TOPIC}.baseline", x_value_path=f"{DECISION_TOPIC}.y_bar",
                          label="ybar", line_size=6.0)]))
    decision_text = fl.RawMessagesPanel(title="decision (label, ybar, margin)", config=fl.RawMessagesConfig(
        topic_path=DECISION_TOPIC, expansion="all"))
    estimate = fl.RawMessagesPanel(title="estimate", config=fl.RawMessagesConfig(topic_path="/s2l/com/estimate"))
    diagnostics = fl.DiagnosticsSummaryPanel(title="diagnostics", config=fl.DiagnosticsSummaryConfig(
        topic_to_render="/diagnostics"))
    trial = fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=states), fl.SplitItem(proportion=2, content=decision)])),
        fl.SplitItem(content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=decision_text), fl.SplitItem(content=estimate),
            fl.SplitItem(content=diagnostics)]))])
    return fl.Layout(content=fl.TabContainer(tabs=[
        fl.TabItem(title="Gauges", content=gauges),
        fl.TabItem(title="Camera", content=camera),
        fl.TabItem(title="Trial", content=trial)]))


def layout_json(channels: Sequence[str] = DEFAULT_CHANNELS) -> str:
    """The layout as the JSON text Foxglove imports (indented, newline at the end)."""
    import json

    return json.dumps(json.loads(build_layout(channels).to_json()), indent=2) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m s2l_tasks.viz_layout",
                                 description="Write the Foxglove layout for a set of gauge channel names.")
    ap.add_argument("--channels", default=",".join(DEFAULT_CHANNELS), help="comma list, or a range like ai0:11")
    ap.add_argument("--out", required=True, help="layout file to write (must not exist)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    if out.exists():
        print(f"{out} already exists; choose a new --out", file=sys.stderr)
        return 1
    try:
        text = layout_json(channel_names(a.channels))
    except ValueError as exc:
        print(f"viz_layout: {exc}", file=sys.stderr)
        return 1
    out.write_text(text)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

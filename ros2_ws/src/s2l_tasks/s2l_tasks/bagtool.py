"""s2l-bag: look at, repair and replay shake2learn bags (rosbag2 folders, MCAP storage).

    s2l-bag info PATH                 per-topic types, counts, rates; duration; files
    s2l-bag recover PATH [--out DIR]  make a killed recording a valid bag: a new one, PATH.recovered
                                      (or DIR); PATH itself is only read
    s2l-bag play PATH [--rate R] [--loop] [--start-offset S] [--topics T ...] [--no-clock]
                                      start the player node on the bag
    s2l-bag export PATH... --out DIR [--formats parquet bag] [--sensing S] [--window S] ...
                                      the trials as a Parquet table (one row per sample) and a
                                      bag with one Float64 topic per channel, for pandas,
                                      Foxglove and PlotJuggler (s2l_tasks.bag_export)

Exit status: 0 ok, 1 the bag cannot be read/recovered (the message says why), 2 usage errors.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from s2l_common.bags.metadata import read_metadata
from s2l_common.bags.reading import BagSummary, bag_summary


def info_text(path: Path, summary: BagSummary | None = None) -> str:
    """Summary of a bag from its index (no message is read).

    Args:
        path: the bag folder.
        summary: its ``bag_summary`` when already read.

    Raises:
        BagReadError: not a readable bag (a killed recording gets the `s2l-bag recover` hint).
    """
    summary = summary or bag_summary(path)
    duration_s = summary.duration_ns * 1e-9
    unlisted = f" (not listed in metadata.yaml, not read: {', '.join(f.name for f in summary.unlisted)})" \
        if summary.unlisted else ""
    lines = [f"bag:      {path}",
             f"files:    {', '.join(read_metadata(path)['relative_file_paths'])}{unlisted}",
             f"duration: {duration_s:.3f} s",
             f"start:    {summary.start_ns * 1e-9:.3f} s (log time)" if summary.message_count else "start:    -",
             f"messages: {summary.message_count}",
             f"{'topic':<28} {'type':<36} {'count':>8} {'rate [Hz]':>10}"]
    for name in sorted(summary.topics):
        t = summary.topics[name]
        rate = f"{t.count / duration_s:10.2f}" if duration_s > 0 else f"{'-':>10}"
        lines.append(f"{name:<28} {t.type:<36} {t.count:>8} {rate}")
    return "\n".join(lines)


def cmd_info(args) -> int:
    summary = bag_summary(args.path)
    print(info_text(Path(args.path), summary))
    if summary.unlisted:   # after the table, so that it is the last thing on the screen
        print(f"s2l-bag info: warning: {summary.unlisted_warning()}", file=sys.stderr)
    return 0


def cmd_recover(args) -> int:
    from .recovery import recover

    report = recover(args.path, args.out)
    print(report.text())
    print(f"recovered bag: {report.folder} ({report.source} is unchanged)")
    return 0


def cmd_play(args) -> int:
    """Run the player executable (same process image: the node's own main)."""
    from .player_node import main as player_main

    params = [f"bag:={args.path}", f"rate:={args.rate}", f"loop:={'true' if args.loop else 'false'}",
              f"start_offset_s:={args.start_offset}",
              f"publish_clock:={'false' if args.no_clock else 'true'}"]
    if args.topics:
        params.append("topics:=[" + ",".join(f"'{t}'" for t in args.topics) + "]")
    if args.wait_for:
        params.append("wait_for_subscribers:=[" + ",".join(f"'{t}'" for t in args.wait_for) + "]")
    ros_args = ["--ros-args"] + [x for p in params for x in ("-p", p)]
    return player_main([sys.argv[0], *ros_args]) or 0


class _Progress:
    """tqdm bars on stderr for the export's stages (or nothing with --no-progress)."""

    UNITS = {"read": ("msg", "reading"), "parquet": ("trial", "Parquet"), "bag": ("msg", "per-channel bag")}

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.stage = None
        self.bar = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        if stage != self.stage:
            self.close()
            from tqdm import tqdm

            unit, what = self.UNITS[stage]
            self.stage = stage
            self.bar = tqdm(total=total if total > 0 else None, unit=unit, unit_scale=unit == "msg",
                            desc=f"s2l-bag export: {what}", file=sys.stderr)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def cmd_export(args) -> int:
    from .bag_export import export_trials

    out = Path(args.out)
    if out.exists():
        raise ValueError(f"{out} already exists; choose a new --out folder (nothing is ever overwritten)")
    missing = [p for p in args.path if not os.path.exists(p)]
    if missing:
        raise ValueError(f"{', '.join(missing)} does not exist; give rosbag2 folders")
    formats = set(args.formats)
    parquet = out / "trials.parquet" if "parquet" in formats else None
    bag = out / "channels" if "bag" in formats else None
    progress = _Progress(not args.no_progress)
    out.mkdir(parents=True)
    try:
        res = export_trials(args.path, parquet=parquet, bag=bag, sensing=args.sensing, window_s=args.window,
                            delay_s=args.delay, label_file=args.labels, skip_bad=args.skip_bad_trials,
                            progress=progress)
    except BaseException:
        progress.close()
        if not any(out.iterdir()):
            out.rmdir()        # nothing written: leave no empty folder behind
        raise
    progress.close()
    print(f"exported {res.n_trials} trials, {res.n_samples} samples of {len(res.channels)} {args.sensing} "
          f"channels from {', '.join(args.path)}")
    for s in res.skipped:
        print(f"  skipped {s['trial_id']}: {s['reason']}")
    if res.parquet is not None:
        print(f"  table: {res.parquet}   (pandas.read_parquet; one row per sample: trial_id, label, "
              f"t_since_shake_end_s, {res.channels[0]} ...)")
    if res.bag is not None:
        print(f"  bag:   {res.bag}   ({len(res.channels)} Float64 topics, e.g. "
              f"{sorted(t for t in res.bag_counts if '/ch/' in t)[0]}; trial events and estimates copied)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="s2l-bag", description="shake2learn bag tool (rosbag2 + MCAP)")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="per-topic counts, rates and the duration of a bag")
    p.add_argument("path")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("recover", help="turn a killed recording into a valid bag, written as a new "
                       "bag beside it (PATH.recovered); PATH is only read",
                       description="Read every .mcap of PATH up to where the kill cut it off and write "
                       "a complete bag of everything readable to a new folder, PATH.recovered by "
                       "default (the path is printed). PATH itself is never changed. A file that is "
                       "damaged or no MCAP file is refused with its parse error (exit status 1).")
    p.add_argument("path", help="the bag folder left by the killed recorder")
    p.add_argument("--out", default=None, help="the new folder for the recovered bag (must not exist; "
                   "default: PATH.recovered beside PATH)")
    p.set_defaults(func=cmd_recover)
    p = sub.add_parser("play", help="replay a bag (starts the player node)")
    p.add_argument("path")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor; 0 = as fast as possible")
    p.add_argument("--loop", action="store_true")
    p.add_argument("--start-offset", type=float, default=0.0, help="skip this much of the start [s]")
    p.add_argument("--topics", nargs="+", default=None, help="only these topics")
    p.add_argument("--wait-for", nargs="+", default=None,
                   help="topics that need a subscriber before playing starts")
    p.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    p.set_defaults(func=cmd_play)
    p = sub.add_parser("export", help="trials to a Parquet table and a per-channel bag (pandas, Foxglove, "
                       "PlotJuggler)")
    p.add_argument("path", nargs="+", help="rosbag2 folder(s) (recorded or from s2l-sim generate)")
    p.add_argument("--out", required=True, help="new folder for trials.parquet and channels/ (must not exist)")
    p.add_argument("--formats", nargs="+", choices=("parquet", "bag"), default=["parquet", "bag"],
                   help="what to write (default: both)")
    p.add_argument("--sensing", choices=("bending", "camera"), default="bending",
                   help="gauge channels or marker coordinates (default: bending)")
    p.add_argument("--window", type=_positive, default=None,
                   help="only this many seconds of each trial from SHAKE_END + delay (default: the "
                        "whole recorded ringdown, to its WINDOW_END)")
    p.add_argument("--delay", type=_non_negative, default=0.0, help="start after SHAKE_END [s] (default 0)")
    p.add_argument("--labels", metavar="FILE", help="label override file (CSV or YAML keyed by trial_id)")
    p.add_argument("--skip-bad-trials", action="store_true",
                   help="leave out trials with gaps or NaN samples instead of failing")
    p.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")
    p.set_defaults(func=cmd_export)
    return ap


def _positive(text: str) -> float:
    v = float(text)
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return v


def _non_negative(text: str) -> float:
    v = float(text)
    if not (v >= 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a number of seconds >= 0, got {text!r}")
    return v


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.command not in ("play", "export") and not os.path.exists(args.path):
        print(f"s2l-bag {args.command}: {args.path} does not exist", file=sys.stderr)
        return 1
    try:
        return args.func(args)
    except (ValueError, RuntimeError, OSError) as exc:  # BagReadError, RecordingError, PlaybackError
        print(f"s2l-bag {args.command}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())

"""s2l-bag: look at, repair and replay shake2learn bags (rosbag2 folders, MCAP storage).

    s2l-bag info PATH                 per-topic types, counts, rates; duration; files
    s2l-bag recover PATH [--out DIR]  make a killed recording a valid bag (in place, or into DIR)
    s2l-bag play PATH [--rate R] [--loop] [--start-offset S] [--topics T ...] [--no-clock]
                                      start the player node on the bag

Exit status: 0 ok, 1 the bag cannot be read/recovered (the message says why), 2 usage errors.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from s2l_common.bags.metadata import read_metadata
from s2l_common.bags.reading import bag_summary


def info_text(path: Path) -> str:
    """Summary of a bag from its index (no message is read).

    Raises:
        BagReadError: not a readable bag (a killed recording gets the `s2l-bag recover` hint).
    """
    summary = bag_summary(path)
    duration_s = summary.duration_ns * 1e-9
    lines = [f"bag:      {path}",
             f"files:    {', '.join(read_metadata(path)['relative_file_paths'])}",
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
    print(info_text(Path(args.path)))
    return 0


def cmd_recover(args) -> int:
    from .recovery import recover

    report = recover(args.path, args.out)
    print(report.text())
    print(f"recovered bag: {report.folder}")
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


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="s2l-bag", description="shake2learn bag tool (rosbag2 + MCAP)")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="per-topic counts, rates and the duration of a bag")
    p.add_argument("path")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("recover", help="turn a killed recording into a valid bag")
    p.add_argument("path", help="the bag folder left by the killed recorder")
    p.add_argument("--out", default=None, help="write the recovered bag to this new folder instead "
                   "of repairing PATH in place")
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
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.command != "play" and not os.path.exists(args.path):
        print(f"s2l-bag {args.command}: {args.path} does not exist", file=sys.stderr)
        return 1
    try:
        return args.func(args)
    except (ValueError, RuntimeError, OSError) as exc:  # BagReadError, RecordingError, PlaybackError
        print(f"s2l-bag {args.command}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())

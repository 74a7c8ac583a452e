"""s2l-collect: labelled training trials on a running graph (the CollectTrials action), from a shell.

    s2l-collect --count 14 --container bar --mass 60 --label +3
    s2l-collect --count 10 --container cross --mass 100 --label coor2 --timeout 900

Sends one CollectTrials goal to the sequencer (/s2l/collect_trials), shows the progress from its
feedback (a bar over the trials and each state), and prints a summary: trials collected of those
asked for, their ids, the sequencer's message. The recorder of the graph records the trials with
their labels in the TrialEvents: that bag is the training set (`s2l-train BAG`). Works with rclpy
alone (the PyPI setup) and on a full ROS install.

Exit status: 0 all trials collected, 1 fewer (aborted, cancelled, timed out, no server: the
message says what to do), 2 bad options.
"""
from __future__ import annotations

import argparse
import sys
import time

from s2l_common.labels import BAR_LABELS, CROSS_LABELS, label_key

from .goal_client import GoalError, client_node, send_goal

ACTION = "/s2l/collect_trials"
LABELS = {"bar": tuple(BAR_LABELS), "cross": tuple(CROSS_LABELS)}


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _count(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 10000:
        raise argparse.ArgumentTypeError(f"must be a whole number of trials 1..10000, got {text!r}")
    return int(text)


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not 0 < v < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="s2l-collect", description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=_count, required=True, help="trials to run")
    ap.add_argument("--container", choices=sorted(LABELS), required=True, help="the container held")
    ap.add_argument("--mass", type=_positive, required=True, help="payload mass [g]")
    ap.add_argument("--label", required=True,
                    help="where the payload is: bar -4..+4 (cells from the grasp, e.g. +3), cross coor1..coor4")
    ap.add_argument("--timeout", type=_positive, default=None,
                    help="longest wait for all trials [s] (default: 60 s per trial)")
    ap.add_argument("--server-timeout", type=_positive, default=15.0,
                    help="longest wait for the sequencer's action server [s] (default 15)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar (state lines stay)")
    return ap


def parse_args(argv=None) -> argparse.Namespace:
    ap = build_parser()
    a = ap.parse_args(argv)
    a.label = label_key(a.label)
    if a.label not in LABELS[a.container]:
        ap.error(f"--label {a.label!r} is not a {a.container} position; allowed: {', '.join(LABELS[a.container])}")
    return a


def main(argv=None) -> int:
    a = parse_args(argv)
    from s2l_msgs.action import CollectTrials

    timeout = a.timeout or 60.0 * a.count
    bar = None
    if not a.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=a.count, unit="trial", desc="s2l-collect", file=sys.stderr)
    t0 = time.monotonic()
    last_state = [""]

    def feedback(fb) -> None:
        if bar is not None:
            bar.update(int(fb.done) - bar.n)
        if fb.state != last_state[0]:
            last_state[0] = fb.state
            line = f"  {time.monotonic() - t0:7.2f} s  trial {min(int(fb.done) + 1, a.count)}/{a.count}  {fb.state}"
            (bar.write if bar is not None else print)(line)

    print(f"s2l-collect: {a.count} trials, {a.container} with {a.mass:g} g at {a.label} -> {ACTION}", flush=True)
    goal = CollectTrials.Goal(count=a.count, container=a.container, payload_mass_g=float(a.mass), label=a.label)
    try:
        with client_node("s2l_collect") as (node, executor):
            status, result = send_goal(node, executor, CollectTrials, ACTION, goal, timeout,
                                       server_timeout=a.server_timeout, on_feedback=feedback)
    except GoalError as exc:
        if bar is not None:
            bar.close()
        print(f"s2l-collect: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        print("s2l-collect: interrupted; the goal was cancelled", file=sys.stderr)
        return 130
    if bar is not None:
        bar.update(int(result.collected) - bar.n)
        bar.close()
    from action_msgs.msg import GoalStatus

    ok = status == GoalStatus.STATUS_SUCCEEDED and result.collected == a.count
    print("summary")
    print(f"  collected   {result.collected} of {a.count} trials ({a.container}, {a.mass:g} g at {a.label})")
    print(f"  trial ids   {', '.join(result.trial_ids) or '-'}")
    print(f"  sequencer   {result.message or '-'}")
    print(f"  wall time   {time.monotonic() - t0:.1f} s")
    print("  next        stop the recorder (or the graph) and train: s2l-train BAG ... --model readout.npz"
          if ok else "  result      INCOMPLETE: see the sequencer's message above and its log")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

"""s2l-regrasp: the live regrasp on a running graph (the Regrasp action, the paper's Task III).

    s2l-regrasp                      # the bar (default)
    s2l-regrasp --container cross --timeout 120

Sends one Regrasp goal to the sequencer (/s2l/regrasp) and prints each state as the feedback
reports it, then the estimate inference_node published for the trial (/s2l/com/estimate: the
decoded label, ȳ, the margin and each candidate's distance) and the result (success, the label and
offset the regrasp used, the bar's tilt after the first and after the second lift). Works with
rclpy alone (the PyPI setup) and on a full ROS install.

Exit status: 0 the regrasp succeeded, 1 it did not (abort, timeout, no server: the message says
what to do), 2 bad options.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from .collect_cli import _Parser, _positive
from .estimate_text import prediction_set_text
from .goal_client import GoalError, client_node, send_goal, spin_until

ACTION = "/s2l/regrasp"
ESTIMATE = "/s2l/com/estimate"


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="s2l-regrasp", description=__doc__.split("\n\n")[0])
    ap.add_argument("--container", choices=("bar", "cross"), default="bar", help="the container held (default bar)")
    ap.add_argument("--timeout", type=_positive, default=180.0, help="longest wait for the result [s] (default 180)")
    ap.add_argument("--server-timeout", type=_positive, default=15.0,
                    help="longest wait for the sequencer's action server [s] (default 15)")
    return ap


def estimate_lines(est) -> list[str]:
    """The printed lines of a ComEstimate."""
    if est.status != "ok":
        return [f"  estimate    none: {est.status}"]
    dist = ", ".join(f"{l} {d:.2f}" for l, d in zip(est.target_labels, est.target_distances))
    ybar = ", ".join(f"{v:+.3f}" for v in est.output)
    lines = [f"  estimate    {est.label}  (ybar [{ybar}], margin {est.margin:.3f}, {est.compute_ms:.2f} ms, "
             f"readout {est.model_id})",
             f"  distances   {dist}"]
    if math.isfinite(est.confidence):
        lines.append(f"  confidence  {est.confidence:.2f}, {prediction_set_text(est)}, "
                     f"OOD score {est.ood_score:.2f} / {est.ood_threshold:.2f}")
    return lines


def _deg(x: float) -> str:
    return "-" if math.isnan(x) else f"{x:.2f} deg"


def main(argv=None) -> int:
    a = build_parser().parse_args(argv)
    from action_msgs.msg import GoalStatus

    from s2l_common.topics import qos_profile
    from s2l_msgs.action import Regrasp
    from s2l_msgs.msg import ComEstimate

    t0 = time.monotonic()

    def feedback(fb) -> None:
        print(f"  {time.monotonic() - t0:7.2f} s  {fb.state:<11s} {fb.detail}", flush=True)

    print(f"s2l-regrasp: {a.container} -> {ACTION}", flush=True)
    try:
        with client_node("s2l_regrasp") as (node, executor):
            estimates: list = []
            node.create_subscription(ComEstimate, ESTIMATE, estimates.append, qos_profile(ESTIMATE))
            status, result = send_goal(node, executor, Regrasp, ACTION, Regrasp.Goal(container=a.container),
                                       a.timeout, server_timeout=a.server_timeout, on_feedback=feedback)
            mine = lambda: next((e for e in reversed(estimates)  # noqa: E731 - the final one, not provisional
                                 if e.trial_id == result.trial_id and not e.provisional), None)
            spin_until(executor, lambda: mine() is not None, 2.0)   # latched: normally already here
            est = mine()
    except GoalError as exc:
        print(f"s2l-regrasp: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("s2l-regrasp: interrupted; the goal was cancelled", file=sys.stderr)
        return 130
    ok = status == GoalStatus.STATUS_SUCCEEDED and result.success
    print("summary")
    print(f"  trial       {result.trial_id or '-'}")
    print(*(estimate_lines(est) if est is not None else [f"  estimate    none received on {ESTIMATE}"]), sep="\n")
    offset = "" if math.isnan(result.offset) else f", offset {result.offset:+.2f} cells"
    if result.shakes > 1:   # re-shake when unsure (sequencer_node max_shakes): the decision fused them
        print(f"  re-shake    {result.shakes} shakes ({result.trial_id}, {result.trial_id}-s2, ...), fused "
              f"confidence {result.confidence:.2f}")
    print(f"  regrasp     {'done' if ok else 'FAILED'}: label {result.label or '-'}{offset}")
    print(f"  tilt        {_deg(result.tilt_before_deg)} -> {_deg(result.tilt_after_deg)} "
          "(first lift -> after the regrasp)")
    print(f"  sequencer   {result.message or '-'}")
    print(f"  wall time   {time.monotonic() - t0:.1f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

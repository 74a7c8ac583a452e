"""`make demo` / `s2l-demo`: the paper's Task III live on the simulated rig, over ROS 2.

1. If the scenario's readout does not exist yet, generate its training trials on the simulated
   rig (`s2l-sim generate`, the paper's protocol: 60 g, 14 trials at o = -3 and 14 at o = +3) and
   train it (`s2l-train`); print its validation over the training candidates (side and cell).
2. Start the whole graph (config/sim_graph.yaml): rig_sim (which tracks the markers on every
   rendered frame when rendering exists), servo_driver over the Maestro pseudo-terminal,
   inference_node, sequencer_node, recorder.
3. Send the Regrasp goal with the payload hidden at o = +4 and print each state as it happens.
4. Print the summary (decoded cell beside the truth, the same rig draw's output stepped without
   ROS beside the live one (s2l_tasks.stepped_twin), the regrasp the rig measured, tilt before
   and after, the paper's result for the task, the verdict, the bag's path), write a PNG of the
   ringdown with the decision, shut everything down and exit 0 (non-zero with the reason when
   anything failed).

`--seed N` picks the simulated rig's random draw (default: the scenario's). `--repeat K` runs K
live runs with seeds N..N+K-1 (default 1..K) on one readout and prints the tally; it exits 0
only when the scenario's claim holds (config/scenarios.yaml `check`; `make demo-check`).

    s2l-demo [--scenario task3] [--seed N] [--repeat K] [--out out/demo] [--rate-factor 1.0] [--retrain]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import pathlib
import subprocess
import sys
import time

import yaml

from .demo_tally import Check, RunRow, judge, reposition_cells, table_lines, tally
from .estimate_text import prediction_set_text
from .graph import GraphError, resolve_graph_path
from .sequencer import MAX_SHAKES_LIMIT
from .session import LiveSession, SessionError

SEED_MAX = 2**31 - 1        # rig_sim's `seed` parameter range


class DemoError(RuntimeError):
    """The demo cannot go on; the message says why and what to look at."""


def _config_dir() -> pathlib.Path:
    return resolve_graph_path("sim_graph").parent


def load_scenarios() -> dict:
    return yaml.safe_load((_config_dir() / "scenarios.yaml").read_text())["scenarios"]


def say(text: str) -> None:
    print(f"[s2l-demo] {text}", flush=True)


def _run(cmd: list[str], what: str) -> None:
    say(f"{what}: {' '.join(cmd)}")
    proc = subprocess.run(cmd)
    if proc.returncode != 0:
        raise DemoError(f"{what} failed (exit {proc.returncode}): {' '.join(cmd)}")


def _sim_params(arm: str) -> dict:
    """The simulated rig's parameters (rig_sim and s2l-sim generate use the defaults)."""
    from s2l_drivers.sim.params import SimParams

    return SimParams.default(arm).to_dict()


def ensure_readout(scenario: dict, out: pathlib.Path, retrain: bool) -> pathlib.Path:
    """The scenario's readout file, trained on simulated trials if it does not exist yet for this
    training recipe and these simulator parameters (a re-calibrated simulator trains anew)."""
    tr = scenario["training"]
    from s2l_inference.core import MODEL_FORMAT_VERSION

    # a new model format (e.g. the calibration of format 3) trains anew too
    recipe = {"training": tr, "sim_params": _sim_params(tr["arm"]), "model_format": MODEL_FORMAT_VERSION}
    key = hashlib.sha256(json.dumps(recipe, sort_keys=True, default=str).encode()).hexdigest()[:10]
    name = f"{tr['container']}_{tr['mass']:g}g_{'_'.join(tr['positions'])}_{tr['representation']}_{key}"
    model = out / "readouts" / f"{name}.npz"
    if model.exists() and not retrain:
        say(f"readout: {model} (exists; --retrain makes it anew)")
        return model
    bag = out / "training" / name
    if bag.exists():
        import shutil
        shutil.rmtree(bag)
    bag.parent.mkdir(parents=True, exist_ok=True)
    model.parent.mkdir(parents=True, exist_ok=True)
    say(f"no readout yet: generating {len(tr['positions']) * tr['trials']} training trials on the simulated rig")
    _run(["s2l-sim", "generate", "--arm", tr["arm"], "--container", tr["container"], "--mass", str(tr["mass"]),
          "--positions", *tr["positions"], "--trials", str(tr["trials"]), "--seed", str(tr["seed"]),
          "--out", str(bag)], "training trials")
    # validated among the training candidates (the model itself does not depend on them)
    _run(["s2l-train", str(bag), "--representation", tr["representation"], "--model", str(model),
          "--report", str(model.with_suffix(".json")), "--candidates", *tr["positions"]], "training the readout")
    return model


# ------------------------------------------------------------------------------ what is printed
def training_validation(report: dict, positions: list) -> dict:
    """Side and cell accuracy of s2l-train's held-out outputs (its JSON report), decoded by the
    readout core among the training candidates. side is None for a scheme without sides (cross)."""
    import numpy as np

    from s2l_inference.core import TargetScheme

    v = report["validation"]
    scheme = TargetScheme.from_dict(report["parameters"]["scheme"])
    labels = [r["label"] for r in v["trials"]]
    outputs = np.array([[math.nan if x is None else x for x in r["output"]] for r in v["trials"]], float)
    candidates = scheme.resolve_all(positions)
    decoded = scheme.decode(outputs, candidates).labels
    side = None
    if scheme.name == "bar":
        side = int(sum(np.sign(o[0]) == np.sign(scheme.vector(l)[0]) for o, l in zip(outputs, labels)))
    return {"protocol": v["protocol"], "n": len(labels), "candidates": candidates, "side": side,
            "cell": int(sum(d == l for d, l in zip(decoded, labels)))}


def print_training_validation(scenario: dict, readout: pathlib.Path) -> str:
    """Print the readout's validation over the training candidates; returns it in short."""
    report = readout.with_suffix(".json")
    try:
        val = training_validation(json.loads(report.read_text()), scenario["training"]["positions"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        say(f"readout validation: no usable s2l-train report at {report} ({exc}); --retrain writes one")
        return "no report"
    n = val["n"]
    parts = ([f"side right {val['side']}/{n}"] if val["side"] is not None else []) + [f"cell right {val['cell']}/{n}"]
    say(f"readout validation (s2l-train {val['protocol']}: each of the {n} training trials held out once, "
        f"decoded among the training candidates {', '.join(val['candidates'])}): {', '.join(parts)}")
    return f"{', '.join(parts)} ({val['protocol']} among {', '.join(val['candidates'])})"


def paper_line(scenario: dict) -> str:
    """What the paper reports for the scenario's task (scenarios.yaml `paper`)."""
    p = scenario.get("paper") or {}
    text = f"{p.get('task', '?')}: {p.get('decoded', 'no reference given')}"
    if p.get("tilt_deg"):
        text += f"; tilt {p['tilt_deg'][0]:.2f} deg -> {p['tilt_deg'][1]:.2f} deg"
    return text


def cells_called_for(rig: dict) -> dict:
    """{label: cells} each inferred label's reposition primitive moves (bar; {} for the cross)."""
    if rig["container"] != "bar":
        return {}
    from s2l_drivers.sim.cli import load_params
    from s2l_drivers.sim.stepper import side_servo_table

    from .primitives import load_primitives

    table = side_servo_table(load_params(rig["arm"], None), "bar", range(-4, 5))
    signed = {n: (v["angle"] if n >= 0 else -v["angle"]) for n, v in table.items() if v["angle"] is not None}
    return reposition_cells({label: p.final({}) for label, p in load_primitives().reposition.items()}, signed)


# ------------------------------------------------------------------------------ the options
class _Parser(argparse.ArgumentParser):
    def error(self, message):   # one line, no usage block: the message names the fix
        self.exit(2, f"{self.prog}: error: {message} (see s2l-demo --help)\n")


def _count(minimum: int, what: str):
    def parse(text: str) -> int:
        if not text.strip().isdigit() or int(text) < minimum or int(text) > SEED_MAX:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return int(text)
    return parse


def build_parser(scenarios: dict) -> argparse.ArgumentParser:
    ap = _Parser(prog="s2l-demo", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="task3", choices=sorted(scenarios),
                    help="what the rig hides and how the readout is trained (config/scenarios.yaml)")
    ap.add_argument("--seed", type=_count(0, f"an integer 0..{SEED_MAX}"),
                    help="the simulated rig's random draw (rig_sim seed); default: the scenario's, "
                         "with --repeat: 1")
    ap.add_argument("--repeat", type=_count(1, "a whole number of runs >= 1"), metavar="K",
                    help="K live runs with seeds SEED..SEED+K-1 on one readout, then the tally; exits 0 "
                         "only when the scenario's claim holds (make demo-check)")
    ap.add_argument("--out", default="out/demo", help="folder for readouts, bags, logs and the figure")
    ap.add_argument("--rate-factor", type=float, default=1.0, help="simulation speed (1 = real time)")
    ap.add_argument("--retrain", action="store_true", help="train the readout anew even if it exists")
    ap.add_argument("--timeout", type=float, default=180.0, help="longest wait for the Regrasp result [s]")
    ap.add_argument("--max-shakes", type=_count(1, "a whole number of shakes 1..5"), default=1, metavar="N",
                    help="re-shake when unsure: up to N shakes per decision, re-grasping first (1 = the "
                         "paper's single shot; docs/readout.md, Re-shake)")
    return ap


def parse_args(argv, scenarios: dict) -> argparse.Namespace:
    ap = build_parser(scenarios)
    args = ap.parse_args(argv)
    if args.max_shakes > MAX_SHAKES_LIMIT:
        ap.error(f"--max-shakes must be 1..{MAX_SHAKES_LIMIT}, got {args.max_shakes}")
    if args.repeat and (args.seed if args.seed is not None else 1) + args.repeat - 1 > SEED_MAX:
        ap.error(f"--seed {args.seed} with --repeat {args.repeat} goes beyond the largest seed {SEED_MAX}")
    return args


def main(argv=None) -> int:
    scenarios = load_scenarios()
    args = parse_args(argv, scenarios)
    scenario = scenarios[args.scenario]
    out = pathlib.Path(args.out).resolve()
    say(f"scenario '{args.scenario}': {scenario['description']}")
    say("this is the live ROS 2 graph on the simulated rig (MuJoCo), not a recording")
    t0 = time.monotonic()
    try:
        readout = ensure_readout(scenario, out, args.retrain)
        validation = print_training_validation(scenario, readout)
        if args.repeat:
            return _repeat(args, scenario, readout, out, validation)
        seed = args.seed if args.seed is not None else int(scenario["rig"]["seed"])
        return _single(args, scenario, readout, out / time.strftime("run-%Y%m%dT%H%M%S"), seed, t0, validation)
    except (DemoError, GraphError) as exc:
        say(f"FAILED: {exc}")
        return 1
    except KeyboardInterrupt:
        say("interrupted")
        return 130


# ------------------------------------------------------------------------------ live runs
def _bag_in(folder: pathlib.Path):
    bags = sorted(p.parent for p in folder.glob("**/metadata.yaml"))
    return bags[-1] if bags else None


def rig_record(bag) -> tuple:
    """What the rig reported in a recording, in one pass over it: the first and last
    /s2l/sim/truth message (None without any) and how long the shake servo command stayed out of
    its rest at the first shake [ms] (rig_sim's diagnostics ``last_shake_out_ms``; NaN when none
    reports it)."""
    from s2l_common.bags import read_messages

    first = last = None
    shake_out_ms = math.nan
    for topic, _, _, msg in read_messages(bag, ["/s2l/sim/truth", "/diagnostics"]):
        if topic == "/s2l/sim/truth":
            first = msg if first is None else first
            last = msg
        elif math.isnan(shake_out_ms):   # the first shake's: a re-shake reports again later
            for status in msg.status:
                if status.name != "rig_sim: simulation":
                    continue
                value = next((kv.value for kv in status.values if kv.key == "last_shake_out_ms"), "nan")
                shake_out_ms = math.nan if value in ("nan", "") else float(value)
    return first, last, shake_out_ms


def live_run(args, scenario: dict, readout, run_dir: pathlib.Path, seed: int, on_feedback=None) -> dict:
    """One Regrasp on a freshly started graph; returns what happened (raises DemoError when the
    graph or the goal failed)."""
    from s2l_drivers.sim.sensors import rendering_available

    rig = scenario["rig"]
    render_ok, why = rendering_available()
    overrides = {"arm": rig["arm"], "container": rig["container"], "payload_mass_g": float(rig["payload_mass_g"]),
                 "payload_position": str(rig["payload_position"]), "seed": int(seed),
                 "rate_factor": float(args.rate_factor), "readout": str(readout), "camera": bool(render_ok),
                 "render": "on" if render_ok else "off", "bag_dir": str(run_dir / "bags"),
                 "maestro_port": f"/tmp/s2l_rig_sim/maestro-{os.getpid()}-{seed}",
                 "ood_action": str(scenario.get("ood_action", "reject")), "max_shakes": int(args.max_shakes)}
    session = LiveSession("sim_graph", overrides, run_dir / "logs")
    if on_feedback is not None:
        rendering = ("available, rig_sim tracks the markers on every rendered frame" if render_ok
                     else f"unavailable ({why})")
        say(f"rendering: {rendering}")
        say(f"starting {', '.join(n.name for n in session.nodes)} (logs: {run_dir / 'logs'})")
        say(f"Regrasp goal sent: container '{rig['container']}', payload hidden at {rig['payload_position']}, "
            f"rig seed {seed}")
    try:
        with session:
            session.wait_until_recorded()   # the bag must hold the whole trial, for replay
            result = session.regrasp(rig["container"], timeout=args.timeout, on_feedback=on_feedback)
            estimate = session.estimate_for(result.trial_id)
            session.stop_recorder()
    except SessionError as exc:
        raise DemoError(str(exc)) from None
    bag = _bag_in(run_dir / "bags")
    if not result.success:
        raise DemoError(f"the sequencer aborted: {result.message} (bag: {bag}, logs: {run_dir / 'logs'})")
    first, last, shake_out_ms = rig_record(bag) if bag is not None else (None, None, math.nan)
    return {"result": result, "estimate": estimate, "bag": bag, "codes": session.exit_codes,
            "first": first, "last": last, "shake_out_ms": shake_out_ms,
            "stepped_offset": stepped_offset(scenario, readout, seed)}


def stepped_offset(scenario: dict, readout, seed: int) -> float:
    """The readout's output ybar[0] on the same rig draw's first trial stepped without ROS
    (s2l_tasks.stepped_twin, rig_sim's parameters): what the live run gives when the host adds
    nothing. NaN for the cross (its readout has no offset)."""
    rig = scenario["rig"]
    if rig["container"] != "bar":
        return math.nan
    from s2l_drivers.sim.cli import load_params
    from s2l_inference.core import Readout

    from .stepped_twin import stepped_trial

    twin = stepped_trial(load_params(rig["arm"], None), "bar", float(rig["payload_mass_g"]),
                         str(rig["payload_position"]), seed)
    return float(Readout.load(readout).predict([twin.window])[0, 0])


def run_row(seed: int, scenario: dict, run: dict, called: dict) -> RunRow:
    """The measured row of one run (rig truth from the recording)."""
    rig, res, est = scenario["rig"], run["result"], run["estimate"]
    row = RunRow(seed=seed, truth=str(rig["payload_position"]), decoded=res.label,
                 offset=float(est.offset) if est is not None and res.shakes <= 1 else float(res.offset),
                 tilt_before=float(res.tilt_before_deg), tilt_after=float(res.tilt_after_deg),
                 shake_out_ms=float(run.get("shake_out_ms", math.nan)),
                 stepped_offset=float(run.get("stepped_offset", math.nan)), bag=str(run["bag"] or ""))
    first, last = run["first"], run["last"]
    if rig["container"] == "bar" and first is not None and not math.isnan(first.grasp_cell):
        row.cells_called = called.get(row.truth)
        row.cells_moved = float(last.grasp_cell - first.grasp_cell)
        row.offset_after = float(last.label)
    return row


def _verdict_text(verdict) -> str:
    return "right" if verdict.right else "WRONG: " + "; ".join(verdict.why)


def _single(args, scenario, readout, run_dir, seed, t0, validation: str) -> int:
    rig = scenario["rig"]
    check = Check.from_scenario(scenario)
    start = [time.monotonic()]

    def feedback(fb):
        say(f"  {time.monotonic() - start[0]:6.2f} s  {fb.state:<11s} {fb.detail}")

    run = live_run(args, scenario, readout, run_dir, seed, on_feedback=feedback)
    row = run_row(seed, scenario, run, cells_called_for(rig))
    verdict = judge(row, check)
    est, bag = run["estimate"], run["bag"]
    figure = None
    if bag is not None and est is not None:
        from .demo_figure import ringdown_figure
        figure = ringdown_figure(bag, run["result"].trial_id, run_dir / "ringdown.png", truth_label=row.truth)
    say("summary")
    print(f"  hidden payload      {rig['payload_mass_g']:g} g at {row.truth} ({rig['container']}), rig seed {seed}")
    if est is not None:
        ybar = f"ybar {est.offset:+.2f} cells, " if check.regrasp else ""
        print(f"  decoded             {est.label} beside the truth {row.truth}  ({ybar}margin {est.margin:.2f},"
              f" compute {est.compute_ms:.2f} ms)")
        if math.isfinite(est.confidence):
            flagged = (" - flagged: the window is unlike the training windows (an offset the readout never "
                       "saw is, by design here)" if est.ood_score > est.ood_threshold else "")
            print(f"  confidence          {est.confidence:.2f}; {prediction_set_text(est)}; OOD score "
                  f"{est.ood_score:.2f} (flag above "
                  f"{est.ood_threshold:.2f}){flagged}")
    if math.isfinite(row.stepped_offset) and est is not None:
        print(f"  stepped twin        the same rig draw stepped without ROS: ybar {row.stepped_offset:+.2f} "
              f"(live - stepped {est.offset - row.stepped_offset:+.2f} cells: what the host changed)")
    if math.isfinite(row.shake_out_ms):
        print(f"  shake               the rig's shake command stayed out {row.shake_out_ms:.0f} ms (the board's "
              f"script: 70 ms and the rig's servo scatter; a longer one decodes higher)")
    res = run["result"]
    if res.shakes > 1:
        print(f"  re-shake            {res.shakes} shakes (re-grasped before each), fused: {res.label}, "
              f"ybar {res.offset:+.2f}, confidence {res.confidence:.2f}")
    if check.regrasp:
        if row.cells_moved is not None:
            print(f"  regrasp             moved {row.cells_moved:+g} cells (the truth {row.truth} calls for "
                  f"{row.cells_called:+d}); the COM is now {row.offset_after:+g} from the grasp")
        print(f"  tilt before/after   {row.tilt_before:.2f} deg -> {row.tilt_after:.2f} deg")
    print(f"  training validation {validation}")
    print(f"  paper               {paper_line(scenario)}")
    print(f"  verdict             {_verdict_text(verdict)}")
    print(f"  bag                 {bag}")
    print(f"  figure              {figure}")
    print(f"  wall time           {time.monotonic() - t0:.1f} s")
    bad = {n: c for n, c in run["codes"].items() if c != 0}
    if bad:
        say(f"nodes did not shut down cleanly: {bad} (logs: {run_dir / 'logs'})")
        return 1
    right = "the one the true COM calls for" if check.regrasp else "the true one"
    say(f"done: decoded {row.decoded} (truth {row.truth}); the {'regrasp' if check.regrasp else 'coordinate'} was "
        + (right if verdict.right else "WRONG (" + "; ".join(verdict.why) + ")"))
    return 0


def _repeat(args, scenario, readout, out, validation: str) -> int:
    rig, check = scenario["rig"], Check.from_scenario(scenario)
    first = args.seed if args.seed is not None else 1
    seeds = list(range(first, first + args.repeat))
    folder = out / time.strftime("repeat-%Y%m%dT%H%M%S")
    called = cells_called_for(rig)
    say(f"{len(seeds)} live runs, rig seeds {seeds[0]}..{seeds[-1]}, one readout; recordings in {folder}")
    rows = []
    for k, seed in enumerate(seeds, 1):
        t = time.monotonic()
        try:
            run = live_run(args, scenario, readout, folder / f"seed-{seed}", seed)
            row = run_row(seed, scenario, run, called)
            bad = {n: c for n, c in run["codes"].items() if c != 0}
            if bad:
                say(f"  (nodes did not shut down cleanly: {bad}; logs: {folder / f'seed-{seed}' / 'logs'})")
        except DemoError as exc:
            row = RunRow(seed=seed, truth=str(rig["payload_position"]), error=f"run failed: {exc}")
        rows.append(row)
        say(f"run {k}/{len(seeds)} (seed {seed}, {time.monotonic() - t:.0f} s): decoded {row.decoded or '-'}, "
            f"{_verdict_text(judge(row, check))}")
    verdicts, criteria = tally(rows, check)
    say(f"tally: scenario '{args.scenario}', {len(rows)} runs")
    for line in table_lines(rows, verdicts, check):
        print("  " + line)
    print(f"  paper: {paper_line(scenario)}")
    print("  here:  " + _here_line(rows, verdicts, check))
    print(f"  training validation: {validation}")
    for c in criteria:
        print("  " + c.line())
    failed = [c for c in criteria if c.required and not c.ok]
    if failed:
        say("check FAILED: " + "; ".join(f"{c.name} in {c.got}/{c.total}, the claim needs >= {c.need}" for c in failed))
        return 1
    say("check passed: " + "; ".join(f"{c.name} in {c.got}/{c.total}" for c in criteria if c.required))
    return 0


def _here_line(rows, verdicts, check) -> str:
    """The runs' decoded labels, side and tilt after, for the comparison with the paper."""
    counts: dict = {}
    for r in rows:
        counts[r.decoded or "-"] = counts.get(r.decoded or "-", 0) + 1
    text = "decoded " + ", ".join(f"{l} x{n}" for l, n in sorted(counts.items()))
    sides = [v.side for v in verdicts if v.side is not None]
    if sides:
        text += f"; side right {sum(sides)}/{len(rows)}"
    tilts = [r.tilt_after for r in rows if not math.isnan(r.tilt_after)]
    if check.regrasp and tilts:
        text += (f"; tilt after {sum(tilts) / len(tilts):.2f} deg on average "
                 f"({min(tilts):.2f}..{max(tilts):.2f})")
    return text


if __name__ == "__main__":
    sys.exit(main())

"""`make demo` / `s2l-demo`: the paper's Task III live on the simulated rig, over ROS 2.

1. If the scenario's readout does not exist yet, generate its training trials on the simulated
   rig (`s2l-sim generate`, the paper's protocol: 60 g, 14 trials at o = -3 and 14 at o = +3) and
   train it (`s2l-train`).
2. Start the whole graph (config/sim_graph.yaml): rig_sim, servo_driver over the Maestro
   pseudo-terminal, camera_tracker on rendered frames when rendering exists, inference_node,
   sequencer_node, recorder.
3. Send the Regrasp goal with the payload hidden at o = +4 and print each state as it happens.
4. Print the summary (inferred offset and margin, tilt before and after, the bag's path), write
   a PNG of the ringdown with the decision, shut everything down and exit 0 (non-zero with the
   reason when anything failed).

    s2l-demo [--scenario task3] [--out out/demo] [--rate-factor 1.0] [--retrain]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import pathlib
import subprocess
import sys
import time

import yaml

from .graph import GraphError, resolve_graph_path
from .session import LiveSession, SessionError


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


def ensure_readout(scenario: dict, out: pathlib.Path, retrain: bool) -> pathlib.Path:
    """The scenario's readout file, trained on simulated trials if it does not exist yet."""
    tr = scenario["training"]
    key = hashlib.sha256(json.dumps(tr, sort_keys=True).encode()).hexdigest()[:10]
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
    _run(["s2l-train", str(bag), "--representation", tr["representation"], "--model", str(model),
          "--report", str(model.with_suffix(".json"))], "training the readout")
    return model


def _bag_in(folder: pathlib.Path):
    bags = sorted(p.parent for p in folder.glob("**/metadata.yaml"))
    return bags[-1] if bags else None


def main(argv=None) -> int:
    scenarios = load_scenarios()
    ap = argparse.ArgumentParser(prog="s2l-demo", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="task3", choices=sorted(scenarios),
                    help="what the rig hides and how the readout is trained (config/scenarios.yaml)")
    ap.add_argument("--out", default="out/demo", help="folder for readouts, bags, logs and the figure")
    ap.add_argument("--rate-factor", type=float, default=1.0, help="simulation speed (1 = real time)")
    ap.add_argument("--retrain", action="store_true", help="train the readout anew even if it exists")
    ap.add_argument("--timeout", type=float, default=180.0, help="longest wait for the Regrasp result [s]")
    args = ap.parse_args(argv)
    scenario = scenarios[args.scenario]
    out = pathlib.Path(args.out).resolve()
    run_dir = out / time.strftime("run-%Y%m%dT%H%M%S")
    say(f"scenario '{args.scenario}': {scenario['description']}")
    say("this is the live ROS 2 graph on the simulated rig (MuJoCo), not a recording")
    t0 = time.monotonic()
    try:
        readout = ensure_readout(scenario, out, args.retrain)
        return _live(args, scenario, readout, run_dir, t0)
    except (DemoError, GraphError) as exc:
        say(f"FAILED: {exc}")
        return 1


def _live(args, scenario, readout, run_dir, t0) -> int:
    from s2l_drivers.sim.sensors import rendering_available

    rig = scenario["rig"]
    render_ok, why = rendering_available()
    say(f"rendering: {'available, camera_tracker runs on rendered frames' if render_ok else 'unavailable (' + why + ')'}")
    overrides = {"arm": rig["arm"], "container": rig["container"], "payload_mass_g": float(rig["payload_mass_g"]),
                 "payload_position": str(rig["payload_position"]), "seed": int(rig["seed"]),
                 "rate_factor": float(args.rate_factor), "readout": str(readout), "camera": bool(render_ok),
                 "render": "on" if render_ok else "off", "bag_dir": str(run_dir / "bags"),
                 "maestro_port": f"/tmp/s2l_rig_sim/maestro-{os.getpid()}"}
    session = LiveSession("sim_graph", overrides, run_dir / "logs")
    say(f"starting {', '.join(n.name for n in session.nodes)} (logs: {run_dir / 'logs'})")
    start = time.monotonic()

    def feedback(fb):
        say(f"  {time.monotonic() - start:6.2f} s  {fb.state:<11s} {fb.detail}")

    try:
        with session:
            say(f"Regrasp goal sent: container '{rig['container']}', payload hidden at {rig['payload_position']}")
            start = time.monotonic()
            result = session.regrasp(rig["container"], timeout=args.timeout, on_feedback=feedback)
            estimate = session.estimate_for(result.trial_id)
            session.stop_recorder()
    except SessionError as exc:
        raise DemoError(str(exc)) from None
    codes = session.exit_codes
    bag = _bag_in(run_dir / "bags")
    if not result.success:
        raise DemoError(f"the sequencer aborted: {result.message} (bag: {bag}, logs: {run_dir / 'logs'})")
    bad = {n: c for n, c in codes.items() if c != 0}
    figure = None
    if bag is not None and estimate is not None:
        from .demo_figure import ringdown_figure
        figure = ringdown_figure(bag, result.trial_id, run_dir / "ringdown.png", truth_label=str(rig["payload_position"]))
    say("summary")
    print(f"  hidden payload      {rig['payload_mass_g']:g} g at {rig['payload_position']} ({rig['container']})")
    if estimate is not None:
        print(f"  inferred            {estimate.label}  (offset {estimate.offset:+.2f} cells, margin {estimate.margin:.2f},"
              f" compute {estimate.compute_ms:.2f} ms)")
    print(f"  tilt before/after   {result.tilt_before_deg:.2f} deg -> {result.tilt_after_deg:.2f} deg"
          "   (paper: 43.15 deg -> 21.51 deg)")
    print(f"  bag                 {bag}")
    print(f"  figure              {figure}")
    print(f"  wall time           {time.monotonic() - t0:.1f} s")
    if bad:
        say(f"nodes did not shut down cleanly: {bad} (logs: {run_dir / 'logs'})")
        return 1
    correct = estimate is not None and estimate.label == str(rig["payload_position"])
    say("done: the COM was " + ("found" if correct else f"MISSED (expected {rig['payload_position']})"))
    return 0


if __name__ == "__main__":
    sys.exit(main())

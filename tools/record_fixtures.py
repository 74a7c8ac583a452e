"""Record the integration-test fixtures under tests/fixtures/ with the live graph.

    scripts/s2l-run python tools/record_fixtures.py [--out tests/fixtures]

1. trains the live readout on generated trials (`s2l-sim generate` + `s2l-train`: 60 g, o = -3/+3,
   14 trials each) -> live_readout.npz;
2. runs the simulated rig's graph twice (payload at -3, then at +3), each time 2 labelled
   CollectTrials, recorded by the graph's recorder -> bags/bar60_m3, bags/bar60_p3 (the live
   inference_node's ComEstimates are in the bags);
3. retrains a readout from the two recorded bags -> retrained.npz (+ .json report);
4. writes estimates.json (the live estimates, for reading) and README.md (what and how).
tests/fixtures/test_fixtures.py checks that replay -> inference reproduces the recorded
estimates and that retraining reproduces retrained.npz.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

from s2l_common.plain import jsonable
from s2l_tasks.session import LiveSession

# Real time: at twice real time the whole graph on a 2-core machine was measured to miss the
# shake's timing in 1-2 of 4 trials (their windows decoded out of distribution, 2026-12-15).
RATE = 1.0


def run(*cmd):
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="tests/fixtures")
    args = ap.parse_args(argv)
    out = pathlib.Path(args.out).resolve()
    bags = out / "bags"
    if bags.exists():
        shutil.rmtree(bags)
    bags.mkdir(parents=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        run("s2l-sim", "generate", "--arm", "bending", "--container", "bar", "--mass", "60", "--positions", "-3",
            "+3", "--trials", "14", "--seed", "2", "--out", str(tmp / "train"), "--no-progress")
        run("s2l-train", str(tmp / "train"), "--representation", "summary", "--model", str(out / "live_readout.npz"),
            "--report", str(tmp / "live_readout.json"), "--no-progress")
        estimates = []
        for label, name, seed in (("-3", "bar60_m3", 21), ("+3", "bar60_p3", 22)):
            overrides = {"container": "bar", "payload_mass_g": 60.0, "payload_position": label, "seed": seed,
                         "rate_factor": RATE, "render": "off", "camera": False,
                         "readout": str(out / "live_readout.npz"), "candidates": "-3,+3",
                         "maestro_port": str(tmp / f"maestro-{name}"), "bag_path": str(bags / name)}
            with LiveSession("sim_graph", overrides, tmp / f"logs-{name}") as session:
                session.wait_until_recorded()
                result = session.collect(2, "bar", 60.0, label, timeout=300)
                session.spin_for(1.0)
                session.stop_recorder()
            assert len(result.trial_ids) == 2, result
            estimates += [{"trial_id": e.trial_id, "label": e.label, "output": list(e.output),
                           "confidence": e.confidence, "prediction_set": list(e.prediction_set),
                           "target_labels": list(e.target_labels), "target_p_values": list(e.target_p_values),
                           "ood_score": e.ood_score, "ood_threshold": e.ood_threshold,
                           "status": e.status} for e in session.estimates]
        run("s2l-train", str(bags / "bar60_m3"), str(bags / "bar60_p3"), "--representation", "summary",
            "--model", str(out / "retrained.npz"), "--report", str(out / "retrained.json"), "--no-progress")
    (out / "estimates.json").write_text(json.dumps(jsonable(estimates), indent=1) + "\n")
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    (out / "README.md").write_text(f"""# Integration-test fixtures (recorded by the live graph)

Recorded on {time.strftime('%Y-%m-%d')} with

    scripts/s2l-run python tools/record_fixtures.py

(the simulated rig's graph, `config/sim_graph.yaml`, at rate factor {RATE:g}; rendering off).

| file | what |
|---|---|
"""
        "| `live_readout.npz` | the readout the live inference_node used: trained on generated trials "
        "(60 g, o = -3/+3, 14 each, seed 2) |\n"
        "| `bags/bar60_m3`, `bags/bar60_p3` | two live sessions, payload 60 g at o = -3 and +3 (rig seeds 21, 22): "
        "2 labelled CollectTrials each, every /s2l topic, the live ComEstimates |\n"
        f"""| `estimates.json` | the live ComEstimates of the four trials (also in the bags) |
| `retrained.npz`, `retrained.json` | `s2l-train bags/bar60_m3 bags/bar60_p3 --representation summary` |
"""
        "| `format1/` | the first model files the project wrote (model format 1), kept as the test of reading "
        "that format; not written by this tool |\n"
        f"""
Total size: {size / 1e6:.2f} MB. `tests/fixtures/test_fixtures.py`: replaying the bags into a fresh
inference_node reproduces the recorded estimates; retraining reproduces `retrained.npz` (1e-6).
""")
    print(f"fixtures written to {out} ({size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

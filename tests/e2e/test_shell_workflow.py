"""The real-rig workflow from a shell, on the simulated rig's graph (config/sim_graph.yaml, every
node a real process, real DDS): s2l-regrasp, s2l-collect and s2l-topic run as subprocesses the way
a user runs them, while a Foxglove WebSocket client (foxglove.sdk.v1) subscribed to s2l_viz (in the
graph by default) receives the gauge samples per channel, the sequencer's state, the estimate and
the decision."""
from __future__ import annotations

import json
import math
import re
import subprocess
from pathlib import Path

import pytest

from foxglove_client import FoxgloveClient
from ros_harness import executable_path, free_port
from s2l_common.bags import deserialize
from s2l_tasks.session import LiveSession

pytestmark = [pytest.mark.ros, pytest.mark.flaky(reruns=1)]
RATE = 2.0
READOUT = Path(__file__).resolve().parents[1] / "fixtures" / "live_readout.npz"
GAUGES = [f"gauge_m{m}_{g}" for m in range(1, 5) for g in "abc"]
WATCHED = ("/s2l/task/state", "/s2l/com/estimate", "/s2l/viz/decision")


def run(exe: str, *args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([executable_path("s2l_tasks", exe), *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def shell(tmp_path_factory):
    out = tmp_path_factory.mktemp("shell")
    port = free_port()
    overrides = {"container": "bar", "payload_mass_g": 60.0, "payload_position": "+4", "seed": 5,
                 "rate_factor": RATE, "render": "off", "camera": False, "readout": str(READOUT),
                 "ood_action": "warn",   # the unseen +4 is out of the training distribution by design
                 "bag_dir": str(out / "bags"), "maestro_port": str(out / "maestro"), "viz_port": port}
    session = LiveSession("sim_graph", overrides, out / "logs")
    fox = FoxgloveClient(f"ws://127.0.0.1:{port}", lambda t: t.startswith("/s2l/bending/ch/") or t in WATCHED)
    with session:
        session.wait_until_recorded()
        fox.start()
        regrasp = run("s2l-regrasp", "--server-timeout", "90", "--timeout", "150")
        collect = run("s2l-collect", "--count", "1", "--container", "bar", "--mass", "60", "--label", "+4",
                      "--server-timeout", "30", "--timeout", "120")
        listing = run("s2l-topic", "list", "--wait", "5")
        echo = run("s2l-topic", "echo", "/s2l/task/state", "-n", "1")
        # averaged over the whole 3 s of send stamps: the sim paces itself against the wall clock
        # and catches up (at most 0.25 s) after a stall under load
        hz = run("s2l-topic", "hz", "/s2l/bending/raw", "--duration", "3", "--window", "1000")
        viz_qos = {i.node_name: i.qos_profile
                   for i in session._node.get_subscriptions_info_by_topic("/s2l/bending/raw")}
        fox.wait(lambda: len(fox.got("/s2l/viz/decision")) >= 2, 10)
        fox.close()
        session.stop_recorder()
    return {"regrasp": regrasp, "collect": collect, "list": listing, "echo": echo, "hz": hz, "fox": fox,
            "viz_qos": viz_qos, "codes": session.exit_codes, "logs": out / "logs"}


def _ok(proc):
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def test_s2l_regrasp_prints_states_estimate_and_tilts(shell):
    out = _ok(shell["regrasp"])
    states = re.findall(r"^\s+[\d.]+ s\s+(\w+)", out, re.M)
    assert states[:2] == ["STANDBY", "APPROACH"] and states[-1] == "DONE", out
    assert {"GRASP", "LIFT", "SHAKE", "RINGDOWN", "INFER", "REPOSITION", "REGRASP"} <= set(states), out
    assert re.search(r"^  estimate    [+-]\d\s+\(ybar \[[+-][\d.]+, [+-][\d.]+\], margin [\d.]+", out, re.M), out
    assert re.search(r"^  distances   -4 [\d.]+, -3 ", out, re.M), out
    assert re.search(r"^  tilt        -?[\d.]+ deg -> -?[\d.]+ deg "
                     r"\(first lift -> after the regrasp\)$", out, re.M), out
    assert "regrasp     done" in out


def test_s2l_collect_shows_progress_and_a_summary(shell):
    out = _ok(shell["collect"])
    assert "trial 1/1  SHAKE" in out and "collected   1 of 1 trials (bar, 60 g at +4)" in out, out
    assert re.search(r"^  trial ids   \d{8}T\d{6}-\d{4}$", out, re.M), out
    assert "s2l-collect" in shell["collect"].stderr      # the tqdm bar


def test_s2l_topic_list_echo_hz(shell):
    listing = _ok(shell["list"])
    row = next(line for line in listing.splitlines() if line.startswith("/s2l/bending/raw "))
    assert "s2l_msgs/msg/SensorBlock" in row and "stream" in row and "50 Hz" in row
    assert any(line.startswith("/s2l/task/state ") and "latched" in line for line in listing.splitlines())
    echoed = _ok(shell["echo"]).split("---")[0]
    # latched: the graph's recent states arrive at once, with their fields
    assert re.search(r"^state: (STANDBY|APPROACH|GRASP|LIFT|SHAKE|RINGDOWN|INFER|RELEASE|REPOSITION|REGRASP|DONE)$",
                     echoed, re.M) and re.search(r"^  stamp: \{sec: \d+, nanosec: \d+\}$", echoed, re.M), echoed
    rate = float(re.search(r"average rate: ([\d.]+) Hz", _ok(shell["hz"])).group(1))
    assert 0.6 * 50 * RATE < rate < 1.4 * 50 * RATE


def test_foxglove_client_receives_gauges_state_and_estimate(shell):
    fox = shell["fox"]
    assert fox.server_info.get("name") == "shake2learn"
    for name in GAUGES:
        got = fox.got(f"/s2l/bending/ch/{name}")
        assert len(got) > 200, name                      # 100 Hz per channel for the whole session
        values = [deserialize(p, "std_msgs/msg/Float64").data for _, p in got]
        assert all(math.isfinite(v) and abs(v) < 10.5 for v in values)
        steps = [b - a for (a, _), (b, _) in zip(got, got[1:])]
        # samples on the 10 ms grid of sim time, in order; best effort may drop a block under load
        assert all(d > 0 and d % 10_000_000 == 0 for d in steps), sorted(set(steps))[:5]
        assert max(set(steps), key=steps.count) == 10_000_000
    states = [deserialize(p, "s2l_msgs/msg/TaskState").state for _, p in fox.got("/s2l/task/state")]
    assert {"SHAKE", "INFER", "DONE"} <= set(states)
    estimates = [deserialize(p, "s2l_msgs/msg/ComEstimate") for _, p in fox.got("/s2l/com/estimate")]
    trial = re.search(r"^  trial       (\S+)", shell["regrasp"].stdout, re.M).group(1)
    est = next(e for e in estimates if e.trial_id == trial)
    decisions = [json.loads(p) for _, p in fox.got("/s2l/viz/decision")]
    d = next(d for d in decisions if d["trial_id"] == trial)
    assert d["label"] == est.label and d["status"] == "ok"
    assert abs(d["y_bar"] - est.output[0]) < 1e-5 and abs(d["margin"] - est.margin) < 1e-5
    assert [t["cell"] for t in d["targets"]] == [float(int(l)) for l in est.target_labels]
    nearest = min(d["targets"], key=lambda t: t["distance"])
    assert nearest["decoded"] and nearest["label"] == est.label


def test_viz_subscribes_best_effort_and_the_graph_shut_down_cleanly(shell):
    from rclpy.qos import ReliabilityPolicy

    assert shell["viz_qos"]["s2l_viz"].reliability == ReliabilityPolicy.BEST_EFFORT
    assert shell["codes"].get("s2l_viz") == 0 and all(c == 0 for c in shell["codes"].values()), shell["codes"]

"""The graph description and the process runner (s2l-graph)."""
from __future__ import annotations

import signal
import subprocess
import time

import pytest

from s2l_tasks.graph import GraphError, GraphRunner, load_graph, parse_overrides, resolve_graph_path


def _graph(tmp_path, text):
    path = tmp_path / "g.yaml"
    path.write_text(text)
    return path


def test_arguments_substitute_with_types_and_conditions(tmp_path):
    path = _graph(tmp_path, """
arguments: {mass: 60.0, pos: "+4", camera: false, name: bar}
nodes:
  - {package: s2l_drivers, executable: rig_sim, required: true,
     parameters: {payload_mass_g: $(arg mass), payload_position: $(arg pos), tag: "c-$(arg name)"}}
  - {package: s2l_drivers, executable: camera_tracker, condition: $(arg camera)}
""")
    args, nodes = load_graph(path, parse_overrides(["mass:=40", "pos:=-3"]))
    assert [n.name for n in nodes] == ["rig_sim"] and nodes[0].required
    assert nodes[0].parameters == {"payload_mass_g": 40, "payload_position": "-3", "tag": "c-bar"}
    _, nodes = load_graph(path, {"camera": True})
    assert [n.name for n in nodes] == ["rig_sim", "camera_tracker"]
    with pytest.raises(GraphError, match="unknown argument.*nope"):
        load_graph(path, {"nope": 1})
    with pytest.raises(GraphError, match="name:=value"):
        parse_overrides(["mass=40"])


@pytest.mark.parametrize("graph,drivers", [("sim_graph", {"rig_sim", "servo_driver"}),
                                           ("rig_graph", {"daq_driver", "servo_driver"})])
def test_the_shipped_graphs_resolve(graph, drivers):
    _, nodes = load_graph(resolve_graph_path(graph), {"camera": True})
    names = {n.name for n in nodes}
    assert drivers | {"camera_tracker", "inference_node", "sequencer_node", "recorder"} <= names
    runner = GraphRunner(nodes)
    for spec in nodes:
        assert runner.command(spec)[0].endswith(f"/lib/{spec.package}/{spec.executable}")


@pytest.mark.ros
def test_runner_stops_the_graph_when_a_required_node_dies(tmp_path):
    path = _graph(tmp_path, f"""
arguments: {{}}
nodes:
  - {{name: healthy, package: s2l_tasks, executable: sequencer_node}}
  - {{name: broken, package: s2l_drivers, executable: servo_driver, required: true,
     parameters: {{state_rate_hz: 0.0}}}}
""")
    _, nodes = load_graph(path)
    runner = GraphRunner(nodes, output=str(tmp_path / "logs"))
    runner.start()
    deadline = time.monotonic() + 30
    while runner.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert runner.failed == "required node 'broken' exited with status 2"
    codes = runner.stop()
    assert codes["healthy"] is not None            # stopped, not left running
    assert "state_rate_hz" in runner.log_tail("broken")


@pytest.mark.ros
def test_s2l_graph_forwards_sigint_and_prefixes_output(tmp_path):
    from ros_harness import executable_path

    path = _graph(tmp_path, """
arguments: {}
nodes:
  - {name: seq_a, package: s2l_tasks, executable: sequencer_node, required: true}
""")
    proc = subprocess.Popen([executable_path("s2l_tasks", "s2l-graph"), str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines = []
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if "sequencer ready" in line:
            break
    assert any(line.startswith("[seq_a] ") and "sequencer ready" in line for line in lines), lines
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out

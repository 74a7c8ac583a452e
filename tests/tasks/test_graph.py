"""The graph description and the process runner (s2l-graph)."""
from __future__ import annotations

import pathlib
import signal
import subprocess
import time

import pytest

from s2l_tasks.graph import GraphError, GraphRunner, parse_overrides, read_graph, resolve_graph_path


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
    nodes = read_graph(path, parse_overrides(["mass:=40", "pos:=-3"])).nodes
    assert [n.name for n in nodes] == ["rig_sim"] and nodes[0].required
    assert nodes[0].parameters == {"payload_mass_g": 40, "payload_position": "-3", "tag": "c-bar"}
    nodes = read_graph(path, {"camera": True}).nodes
    assert [n.name for n in nodes] == ["rig_sim", "camera_tracker"]
    with pytest.raises(GraphError, match="unknown argument.*nope"):
        read_graph(path, {"nope": 1})
    with pytest.raises(GraphError, match="name:=value"):
        parse_overrides(["mass=40"])


@pytest.mark.parametrize("graph,drivers", [("sim_graph", {"rig_sim", "servo_driver"}),
                                           ("rig_graph", {"daq_driver", "servo_driver", "camera_tracker"})])
def test_the_shipped_graphs_resolve(graph, drivers):
    resolved = read_graph(resolve_graph_path(graph), {"camera": True})
    names = {n.name for n in resolved.nodes}
    assert drivers | {"inference_node", "sequencer_node", "recorder"} <= names
    runner = GraphRunner.for_graph(resolved)
    for spec in resolved.nodes:
        cmd = runner.command(spec)
        assert cmd[0].endswith(f"/lib/{spec.package}/{spec.executable}")
        assert cmd[cmd.index("--ros-args"):][:5] == ["--ros-args", "-r", f"__node:={spec.name}", "-r", "__ns:=/s2l"]


def _marker_publishers(graph) -> list[str]:
    """The nodes of a resolved graph that publish camera/markers."""
    def publishes(n) -> bool:
        if n.executable == "camera_tracker":
            return True
        p = n.parameters
        return n.executable == "rig_sim" and bool(p.get("track_markers") or p.get("bypass_tracker"))
    return [n.name for n in graph.nodes if publishes(n)]


@pytest.mark.parametrize("graph", ["sim_graph", "rig_graph"])
def test_the_shipped_graphs_have_one_source_of_markers_with_the_camera_and_none_without(graph):
    path = resolve_graph_path(graph)
    assert _marker_publishers(read_graph(path, {"camera": False})) == []
    with_camera = read_graph(path, {"camera": True})
    assert len(_marker_publishers(with_camera)) == 1
    if graph == "sim_graph":
        # the simulated rig tracks its rendered frames itself: no frame crosses DDS to a tracker
        assert _marker_publishers(with_camera) == ["rig_sim"]
        assert "camera_tracker" not in {n.name for n in with_camera.nodes}


def test_namespace_and_graph_remappings_reach_every_node_after_its_own(tmp_path):
    path = _graph(tmp_path, """
arguments:
  namespace: {default: /s2l, description: where the nodes run}
  clock_topic: /clock
namespace: $(arg namespace)
remappings: {/clock: $(arg clock_topic), bending/raw: /elsewhere}
nodes:
  - {name: a, package: s2l_tasks, executable: sequencer_node, remappings: {bending/raw: /mine}}
  - {name: b, package: s2l_tasks, executable: recorder}
""")
    graph = read_graph(path, {"namespace": "/rig2", "clock_topic": "/rig2/clock"})
    assert graph.namespace == "/rig2" and graph.arguments["namespace"].description == "where the nodes run"
    runner = GraphRunner.for_graph(graph)
    a, b = (runner.command(spec) for spec in graph.nodes)
    rules = lambda cmd: [cmd[i + 1] for i, x in enumerate(cmd) if x == "-r"]  # noqa: E731
    # the node's own rule comes first: ROS applies the first rule that matches
    assert rules(a) == ["__node:=a", "__ns:=/rig2", "bending/raw:=/mine", "/clock:=/rig2/clock"]
    assert rules(b) == ["__node:=b", "__ns:=/rig2", "/clock:=/rig2/clock", "bending/raw:=/elsewhere"]
    with pytest.raises(GraphError, match="not an absolute ROS namespace"):
        read_graph(path, {"namespace": "rig2"})


def test_graph_argument_declarations_are_checked(tmp_path):
    path = _graph(tmp_path, "arguments: {x: {default: 1, help: no}}\nnodes: []\n")
    with pytest.raises(GraphError, match="argument 'x' must be a default value or"):
        read_graph(path)


def test_show_args_lists_every_argument_with_default_and_description(capsys):
    from s2l_tasks.graph import main

    assert main(["sim_graph", "--show-args"]) == 0
    out = capsys.readouterr().out
    graph = read_graph(resolve_graph_path("sim_graph"))
    for a in graph.arguments.values():
        assert f"    '{a.name}':\n        {a.description}\n" in out
    assert "(default: '/s2l')" in out and "(default: 'false')" in out and "(default: '+4')" in out


@pytest.mark.ros
def test_runner_stops_the_graph_when_a_required_node_dies(tmp_path):
    path = _graph(tmp_path, """
arguments: {}
nodes:
  - {name: healthy, package: s2l_tasks, executable: sequencer_node}
  - {name: broken, package: s2l_drivers, executable: servo_driver, required: true,
     parameters: {state_rate_hz: 0.0}}
""")
    runner = GraphRunner.for_graph(read_graph(path), output=str(tmp_path / "logs"))
    runner.start()
    try:
        deadline = time.monotonic() + 30
        while runner.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:   # never leave a node running into the next test, whatever happened
        codes = runner.stop()
    assert runner.failed == "required node 'broken' exited with status 2"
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


def _max_file_size(pid: int) -> str:
    """The soft RLIMIT_FSIZE of a process, as /proc/<pid>/limits spells it."""
    lines = pathlib.Path(f"/proc/{pid}/limits").read_text().splitlines()
    line = next(x for x in lines if x.startswith("Max file size"))
    return line[len("Max file size"):].split()[0]


@pytest.mark.ros
def test_runner_kills_and_restarts_one_node_with_resource_limits(tmp_path):
    """The supervisor side of the runner: a required node killed on purpose (kill) or stopped
    (stop_node) is no failure of the graph until it is started again; restart() brings it back
    with a new process, its log continued; limits apply to the new process only (RLIMIT_FSIZE,
    read back from /proc); unknown nodes and limits are refused by name."""
    import resource

    from s2l_tasks.graph import GraphError

    path = _graph(tmp_path, """
arguments: {}
nodes:
  - {name: seq, package: s2l_tasks, executable: sequencer_node, required: true}
  - {name: other, package: s2l_tasks, executable: sequencer_node,
     parameters: {tick_rate_hz: 10.0}}
""")
    runner = GraphRunner.for_graph(read_graph(path), output=str(tmp_path / "logs"))
    runner.start()

    def ready(name, count=1):
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if runner.log_tail(name, 200).count("sequencer ready") >= count:
                return True
            time.sleep(0.1)
        return False
    try:
        assert ready("seq") and ready("other")
        first = runner.procs["seq"].pid
        assert runner.kill("seq") == -signal.SIGKILL
        assert runner.poll() is None                     # killed on purpose: the graph goes on
        with pytest.raises(GraphError, match="'other' is running"):
            runner.start_node("other")
        proc = runner.start_node("seq", limits={"RLIMIT_FSIZE": 3_000_000})
        assert proc.pid != first and runner.starts["seq"] == 2 and ready("seq", 2)
        own = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        own = "unlimited" if own == resource.RLIM_INFINITY else str(own)
        assert own != "3000000"
        assert _max_file_size(proc.pid) == "3000000" and _max_file_size(runner.procs["other"].pid) == own
        log = (tmp_path / "logs" / "seq.log").read_text()
        assert log.count("sequencer ready") == 2
        assert "--- s2l-graph: start 2 of seq with {'RLIMIT_FSIZE': 3000000}" in log

        restarted = runner.restart("seq", sig=signal.SIGINT)
        assert restarted.pid != proc.pid and ready("seq", 3) and runner.poll() is None
        assert _max_file_size(restarted.pid) == own     # no limits given: the runner's own
        assert runner.stop_node("other", timeout=10) == 0 and runner.poll() is None   # not required anyway
        with pytest.raises(GraphError, match="no node 'nope'.*seq, other"):
            runner.restart("nope")
        with pytest.raises(GraphError, match="unknown resource limit 'FSIZE'"):
            runner.start_node("other", limits={"FSIZE": 1})
        restarted.kill()                                  # a crash nobody asked for
        restarted.wait()
        assert runner.poll() == f"required node 'seq' exited with status {-signal.SIGKILL}"
    finally:
        codes = runner.stop()
    assert set(codes) == {"seq", "other"}

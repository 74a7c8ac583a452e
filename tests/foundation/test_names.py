"""Every node uses relative names from the name contract (s2l_common.topics) and lands in /s2l
unless told otherwise; `-r __ns:=...` and `-r <name>:=...` work on the real executables.

- statically: each `*_node.py` passes rclpy (publishers, subscriptions, services, action
  servers) a relative name of the tables, or a global one (/diagnostics, /clock);
- the default namespace of s2l_common.node_main, checked with `resolve_topic_name`;
- a real executable (sequencer_node: publishers, a service and two actions, no hardware) over
  DDS: in /s2l by default, in /rig2 with `-r __ns:=/rig2`, and one topic remapped.
"""
from __future__ import annotations

import ast
import pathlib

import pytest

from s2l_common.topics import ACTIONS, CLOCK, DIAGNOSTICS, NAMESPACE, SERVICES, TOPICS

SRC = pathlib.Path(__file__).resolve().parents[2] / "ros2_ws" / "src"
NODE_FILES = sorted(SRC.glob("*/s2l_*/*_node.py"))
#: the rclpy call -> which table its name must be in
CALLS = {"create_publisher": "topic", "create_subscription": "topic", "create_service": "service",
         "create_client": "service", "ActionServer": "action", "ActionClient": "action"}
KNOWN = {"topic": {t.relative for t in TOPICS.values()} | {DIAGNOSTICS.name, CLOCK.name},
         "service": {s.relative for s in SERVICES.values()},
         "action": {a.relative for a in ACTIONS.values()}}


def _names_used(path: pathlib.Path):
    """(call, name or None, line) for every rclpy entity a module creates; the name is resolved
    when it is a string literal or a module-level string constant."""
    tree = ast.parse(path.read_text())
    constants = {t.id: n.value.value for n in tree.body if isinstance(n, ast.Assign)
                 and isinstance(n.value, ast.Constant) and isinstance(n.value.value, str)
                 for t in n.targets if isinstance(t, ast.Name)}
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        call = getattr(node.func, "attr", getattr(node.func, "id", ""))
        if call not in CALLS:
            continue
        arg = (node.args[2 if call.startswith("Action") else 1]
               if len(node.args) > (2 if call.startswith("Action") else 1) else None)
        if isinstance(arg, ast.Constant):
            yield call, arg.value, node.lineno
        elif isinstance(arg, ast.Name) and arg.id in constants:
            yield call, constants[arg.id], node.lineno
        elif (isinstance(arg, ast.Attribute) and arg.attr == "name"
              and getattr(arg.value, "id", "") in ("DIAGNOSTICS", "CLOCK")):
            yield call, {"DIAGNOSTICS": DIAGNOSTICS.name, "CLOCK": CLOCK.name}[arg.value.id], node.lineno
        else:
            yield call, None, node.lineno


def test_node_modules_found():
    assert {p.stem for p in NODE_FILES} >= {"rig_sim_node", "servo_driver_node", "daq_driver_node",
                                            "camera_tracker_node", "inference_node", "sequencer_node",
                                            "recorder_node", "player_node"}


@pytest.mark.parametrize("path", NODE_FILES, ids=[p.stem for p in NODE_FILES])
def test_nodes_use_relative_names_of_the_contract(path):
    for call, name, line in _names_used(path):
        if name is None:
            continue   # computed: a parameter (camera_tracker's image_topic) or a bag's topics (player)
        where = f"{path.name}:{line}: {call}({name!r})"
        assert not name.startswith(NAMESPACE + "/"), f"{where}: use the relative name {name[len(NAMESPACE) + 1:]!r}"
        assert name in KNOWN[CALLS[call]], f"{where}: not a {CALLS[call]} of s2l_common.topics"


def test_every_name_of_the_contract_is_used_by_a_node():
    used = {name for path in NODE_FILES for _, name, _ in _names_used(path) if name}
    for kind in ("service", "action"):
        assert KNOWN[kind] <= used, f"{kind}s no node serves: {sorted(KNOWN[kind] - used)}"
    unpublished = {t.relative for t in TOPICS.values() if "/_action/" not in t.name} - used
    assert unpublished == set(), f"topics of the table no node uses: {sorted(unpublished)}"


@pytest.mark.parametrize("cli,expected", [
    ([], {"bending/raw": "/s2l/bending/raw", "/clock": "/clock"}),
    (["--ros-args", "-r", "__ns:=/rig2"], {"bending/raw": "/rig2/bending/raw", "/diagnostics": "/diagnostics"}),
    (["--ros-args", "-r", "probe:__ns:=/rig3"], {"bending/raw": "/rig3/bending/raw"}),
    (["--ros-args", "-r", "bending/raw:=/foo", "--"], {"bending/raw": "/foo", "com/estimate": "/s2l/com/estimate"}),
    (["--ros-args", "-r", "__ns:=/rig2", "-r", "/clock:=/rig2/clock"], {"/clock": "/rig2/clock"}),
])
def test_default_namespace_unless_the_command_line_names_one(cli, expected):
    import rclpy

    from s2l_common.node_main import with_default_namespace

    context = rclpy.Context()
    rclpy.init(args=with_default_namespace(["probe_exe", *cli]), context=context)
    try:
        node = rclpy.create_node("probe", context=context)
        assert {name: node.resolve_topic_name(name) for name in expected} == expected
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def _publishers(ros, topic):
    """(namespace, name) of the topic's publishers whose node is discovered by now."""
    return [(i.node_namespace, i.node_name) for i in ros.node.get_publishers_info_by_topic(topic)
            if i.node_name != "_NODE_NAME_UNKNOWN_"]


@pytest.mark.ros
def test_executable_in_s2l_by_default_and_moved_or_remapped_from_the_command_line(ros):
    from rclpy.action import ActionClient

    from s2l_msgs.action import Regrasp

    default = ros.launch("s2l_tasks", "sequencer_node")
    assert ros.spin_until(lambda: _publishers(ros, "/s2l/task/state"), timeout=30), ros.stop(default)
    assert _publishers(ros, "/s2l/task/state") == [("/s2l", "sequencer_node")]
    ros.stop(default)

    moved = ros.launch("s2l_tasks", "sequencer_node", "--ros-args", "-r", "__ns:=/rig2", "-r", "task/goals:=/foo")
    client = ActionClient(ros.node, Regrasp, "/rig2/regrasp")
    assert ros.spin_until(client.server_is_ready, timeout=30), ros.stop(moved)
    services = dict(ros.node.get_service_names_and_types())
    assert "/rig2/sequencer/abort" in services and "/s2l/sequencer/abort" not in services
    assert ros.spin_until(lambda: ros.node.get_publishers_info_by_topic("/foo"), timeout=10)
    assert ros.spin_until(lambda: _publishers(ros, "/rig2/task/state"), timeout=10)
    assert _publishers(ros, "/rig2/task/state") == [("/rig2", "sequencer_node")]
    assert ros.node.get_publishers_info_by_topic("/rig2/task/goals") == []
    assert ros.spin_until(lambda: not ros.node.get_publishers_info_by_topic("/s2l/task/state"), timeout=10)
    output = ros.stop(moved)
    assert moved.returncode == 0, output

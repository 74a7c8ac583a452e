"""Each graph's launch file declares exactly the arguments its graph file (and so s2l-graph)
accepts, with the same defaults and descriptions, so `ros2 launch ... --show-args` lists them.

launch / launch_ros are not in the PyPI wheels: the declarations are read from the launch files
with `ast` (the DeclareLaunchArgument calls, as --show-args finds them at the description's top
level). Where launch is importable (a full ROS install), the test also asks launch itself.
"""
from __future__ import annotations

import ast
import importlib.util
import pathlib

import pytest

from s2l_tasks.graph import launch_default, read_graph, resolve_graph_path, unknown_arguments

PKG = pathlib.Path(__file__).resolve().parents[2] / "ros2_ws" / "src" / "s2l_tasks"
GRAPHS = sorted(p.stem for p in (PKG / "config").glob("*_graph.yaml"))


def _literal(node: ast.AST, where: str) -> str:
    try:
        return ast.literal_eval(node)
    except ValueError:
        raise AssertionError(f"{where}: not a literal string (--show-args could not show it)") from None


def declared_in(path: pathlib.Path) -> list[tuple[str, str, str]]:
    """(name, default_value, description) of every DeclareLaunchArgument call, in file order."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if (isinstance(node, ast.Call)
                and getattr(node.func, "id", getattr(node.func, "attr", "")) == "DeclareLaunchArgument"):
            kw = {k.arg: k.value for k in node.keywords}
            name = _literal(node.args[0] if node.args else kw["name"], f"{path.name}: name")
            out.append((name, _literal(kw["default_value"], f"{path.name}: {name} default_value"),
                        _literal(kw["description"], f"{path.name}: {name} description")))
    return out


def graph_actions_argument(path: pathlib.Path):
    calls = [n for n in ast.walk(ast.parse(path.read_text()))
             if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "graph_actions"]
    assert len(calls) == 1, f"{path.name}: expected one graph_actions(...) call"
    return ast.literal_eval(calls[0].args[0]) if calls[0].args else None


def test_every_graph_has_a_launch_file():
    assert GRAPHS == ["rig_graph", "sim_graph"]
    for graph in GRAPHS:
        assert (PKG / "launch" / f"{graph}.launch.py").is_file(), f"no launch/{graph}.launch.py"


@pytest.mark.parametrize("graph", GRAPHS)
def test_launch_file_declares_the_graph_arguments(graph):
    path = PKG / "launch" / f"{graph}.launch.py"
    expected = [(a.name, launch_default(a.default), a.description)
                for a in read_graph(resolve_graph_path(graph)).arguments.values()]
    assert all(description for _, _, description in expected), f"{graph}.yaml: an argument has no description"
    declared = declared_in(path)
    fix = "\n".join(f"        DeclareLaunchArgument({n!r}, default_value={d!r},\n"
                    f"                              description={t!r})," for n, d, t in expected)
    assert declared == expected, f"launch/{graph}.launch.py must declare, in this order:\n{fix}"
    assert graph_actions_argument(path) == graph


def test_generic_launch_file_declares_graph_only():
    path = PKG / "launch" / "s2l_graph.launch.py"
    assert [d[0] for d in declared_in(path)] == ["graph"]
    assert graph_actions_argument(path) is None      # the graph comes from the `graph` argument


@pytest.mark.skipif(importlib.util.find_spec("launch_ros") is None,
                    reason="launch_ros is not in the PyPI wheels (a full ROS install has it)")
@pytest.mark.parametrize("graph", GRAPHS)
def test_launch_shows_the_graph_arguments(graph):
    from launch.launch_description_sources import PythonLaunchDescriptionSource

    source = PythonLaunchDescriptionSource(str(PKG / "launch" / f"{graph}.launch.py"))
    shown = [(a.name, "".join(s.perform(None) for s in a.default_value), a.description)
             for a in source.try_get_launch_description_without_context().get_launch_arguments()]
    assert shown == declared_in(PKG / "launch" / f"{graph}.launch.py")


def test_a_misspelt_launch_argument_is_named():
    declared = read_graph(resolve_graph_path("sim_graph")).arguments
    assert unknown_arguments(["readout:=a.npz", "payload_postion:=+3", "namespace:=/rig2"], declared) \
        == ["payload_postion"]
    assert unknown_arguments(["--debug", "readout:=x"], declared) == []

"""ros2 launch for the graph files: the launch actions that start a resolved graph (s2l_tasks.graph)
with launch_ros, shared by the launch files in launch/ (a full ROS install only: launch and
launch_ros are not in the PyPI wheels; s2l-graph starts the same description without them).

Each launch/<graph>.launch.py declares its graph file's arguments (name, default, description:
what `ros2 launch ... --show-args` lists; tests/tasks/test_launch_args.py keeps them equal to the
YAML) and adds ``graph_actions("<graph>")``: the nodes in a group that pushes the graph's
namespace, each with its remappings and then the graph's.
"""
from __future__ import annotations

import os
import sys

from launch.actions import EmitEvent, GroupAction, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch_ros.actions import Node, PushRosNamespace

from .graph import (
    GraphError,
    launch_default,
    parse_overrides,
    read_graph,
    remapping_rules,
    resolve_graph_path,
    unknown_arguments,
)


def graph_actions(graph: str | None = None) -> list:
    """The launch entities that start a graph file.

    Args:
        graph: a graph name or path (`resolve_graph_path`); None: the value of the launch
            argument `graph` (launch/s2l_graph.launch.py).

    Returns:
        One OpaqueFunction that resolves the graph with the launch arguments at launch time.
    """
    return [OpaqueFunction(function=_launch_graph, kwargs={"graph": graph})]


def _launch_file_given(context) -> bool:
    """Whether the running launch file is the one ros2 launch was given (not an include), so that
    the command line's arguments are this file's to check."""
    current = os.path.basename(str(getattr(context.locals, "current_launch_file_path", "") or ""))
    return bool(current) and any(os.path.basename(a) == current for a in sys.argv)


def _launch_graph(context, graph: str | None):
    name = graph if graph is not None else context.launch_configurations["graph"]
    try:
        path = resolve_graph_path(name)
        declared = read_graph(path).arguments
        accepted = set(declared) | ({"graph"} if graph is None else set())
        unknown = unknown_arguments(context.argv, accepted) if _launch_file_given(context) else []
        if unknown:
            raise GraphError(f"{path}: unknown argument(s) {', '.join(unknown)}; arguments: "
                             f"{', '.join(sorted(accepted))}")
        # every declared argument is a launch configuration (its default as text): override the
        # graph's typed default only where the value differs from it
        given = {k: v for k, v in context.launch_configurations.items()
                 if k in declared and v != launch_default(declared[k].default)}
        resolved = read_graph(path, parse_overrides([f"{k}:={v}" for k, v in given.items()]))
    except GraphError as exc:
        raise RuntimeError(f"s2l graph: {exc}") from None
    actions = [PushRosNamespace(resolved.namespace)]
    for spec in resolved.nodes:
        node = Node(package=spec.package, executable=spec.executable, name=spec.name,
                    parameters=[spec.parameters] if spec.parameters else [],
                    remappings=remapping_rules(spec, resolved.remappings),
                    arguments=spec.arguments, output="screen")
        actions.append(node)
        if spec.required:
            actions.append(RegisterEventHandler(OnProcessExit(
                target_action=node, on_exit=[EmitEvent(event=Shutdown(reason=f"required node {spec.name} exited"))])))
    return [GroupAction(actions, scoped=True)]

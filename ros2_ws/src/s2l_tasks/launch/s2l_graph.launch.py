"""ros2 launch entry for an s2l graph description (the same YAML the s2l-graph runner starts).

    ros2 launch s2l_tasks s2l_graph.launch.py graph:=sim_graph payload_position:=+3

Every `name:=value` given to ros2 launch that names an argument of the graph file overrides it.
"""
import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from s2l_tasks.graph import load_graph, parse_overrides, resolve_graph_path


def _nodes(context):
    graph = LaunchConfiguration("graph").perform(context)
    path = resolve_graph_path(graph)
    declared, _ = load_graph(path)
    overrides = {k: v for k, v in context.launch_configurations.items() if k in declared}
    _, nodes = load_graph(path, parse_overrides([f"{k}:={v}" for k, v in overrides.items()]))
    actions = []
    for spec in nodes:
        node = Node(package=spec.package, executable=spec.executable, name=spec.name,
                    parameters=[spec.parameters] if spec.parameters else [],
                    remappings=list(spec.remappings.items()), arguments=spec.arguments, output="screen")
        actions.append(node)
        if spec.required:
            actions.append(RegisterEventHandler(OnProcessExit(
                target_action=node, on_exit=[EmitEvent(event=Shutdown(reason=f"required node {spec.name} exited"))])))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("graph", default_value="sim_graph",
                              description="graph file: a path or a name in s2l_tasks/config"),
        OpaqueFunction(function=_nodes),
    ])


if __name__ == "__main__":
    print(__doc__, file=sys.stderr)

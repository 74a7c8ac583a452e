"""ros2 launch entry for any s2l graph description (YAML), e.g. your own graph file.

    ros2 launch s2l_tasks s2l_graph.launch.py graph:=/path/to/my_graph.yaml name:=value

The shipped graphs have their own launch files, which declare their arguments (`--show-args`):
launch/sim_graph.launch.py and launch/rig_graph.launch.py. Here only `graph` is declared, since the
arguments depend on the file; every `name:=value` must name an argument of that file (anything
else is refused, as s2l-graph refuses it).
"""
from launch.actions import DeclareLaunchArgument

from launch import LaunchDescription
from s2l_tasks.graph_launch import graph_actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("graph", default_value="sim_graph",
                              description="graph file: a path or a name in s2l_tasks/config"),
        *graph_actions(),
    ])

"""ros2 launch entry for config/sim_graph.yaml: the live graph on the simulated rig (MuJoCo).

    ros2 launch s2l_tasks sim_graph.launch.py --show-args
    ros2 launch s2l_tasks sim_graph.launch.py readout:=readouts/bar60.npz namespace:=/rig2

The same description the project's runner starts (`s2l-graph sim_graph name:=value`), with the same
arguments: each is declared here with the graph file's default and description, so --show-args
lists them and a misspelt one is refused (tests/tasks/test_launch_args.py keeps the two equal).
The nodes run in the namespace `namespace` (/s2l by default).
"""
from launch.actions import DeclareLaunchArgument

from launch import LaunchDescription
from s2l_tasks.graph_launch import graph_actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="/s2l",
                              description="ROS namespace of every node: its topics, services and actions are "
                                          "<namespace>/... (a second rig in the same DDS domain: /rig2)"),
        DeclareLaunchArgument("clock_topic", default_value="/clock",
                              description="the simulation clock's topic, remapped for every node (a second simulated "
                                          "rig in the same domain needs its own, e.g. /rig2/clock)"),
        DeclareLaunchArgument("arm", default_value="bending",
                              description="arm variant: bending (4 modules, 12 gauges) "
                                          "| camera (3 modules, 19 markers)"),
        DeclareLaunchArgument("container", default_value="bar",
                              description="container held by the gripper: bar | cross"),
        DeclareLaunchArgument("payload_mass_g", default_value="60.0",
                              description="hidden payload mass [g]"),
        DeclareLaunchArgument("payload_position", default_value="+4",
                              description="bar: offset o of the payload from the bar centre (-4..+4); "
                                          "cross: coor1..coor4"),
        DeclareLaunchArgument("seed", default_value="7",
                              description="the simulated rig's random draw (grasp, impulse and gauge variability)"),
        DeclareLaunchArgument("rate_factor", default_value="1.0",
                              description="simulation speed: 1 = real time, 2 = twice as fast"),
        DeclareLaunchArgument("render", default_value="auto",
                              description="rendered camera frames: auto | on | off"),
        DeclareLaunchArgument("camera", default_value="false",
                              description="markers from the rendered frames: rig_sim tracks every frame in its "
                                          "process and publishes camera/markers (needs rendering)"),
        DeclareLaunchArgument("readout", default_value="",
                              description="readout model file for inference_node "
                                          "(empty: none; load one with inference/load_readout)"),
        DeclareLaunchArgument("candidates", default_value="",
                              description="comma-separated candidate labels, e.g. \"-3,+3\" "
                                          "(empty: all of the readout's)"),
        DeclareLaunchArgument("ood_action", default_value="reject",
                              description="a window the readout flags out of distribution: reject (no label) | "
                                          "warn (estimate + flag)"),
        DeclareLaunchArgument("online_update", default_value="false",
                              description="labelled trials (CollectTrials) update the live readout (Readout.update, "
                                          "the exact refit; docs/inference_node.md)"),
        DeclareLaunchArgument("online_update_dir", default_value="",
                              description="folder inference_node saves each online update to "
                                          "(<model>.update<N>.npz; empty: in memory only)"),
        DeclareLaunchArgument("max_shakes", default_value="1",
                              description="re-shake when unsure: the most shakes per regrasp decision (1 = the "
                                          "paper's single shot; a calibrated readout re-grasps and shakes again "
                                          "while its confidence is below 1 - reshake_error_rate)"),
        DeclareLaunchArgument("reshake_error_rate", default_value="0.1",
                              description="the accepted share of wrong decisions that sets the re-shake's "
                                          "confidence threshold (1 - it)"),
        DeclareLaunchArgument("bag_dir", default_value="out/bags",
                              description="recorder output folder (a new recording folder in it per run)"),
        DeclareLaunchArgument("bag_path", default_value="",
                              description="or the exact recording folder (must not exist)"),
        DeclareLaunchArgument("maestro_port", default_value="/tmp/s2l_rig_sim/maestro",
                              description="path of the simulated Maestro's pseudo-terminal (one per rig)"),
        DeclareLaunchArgument("primitives", default_value="",
                              description="motion primitives YAML (empty: the package's config/primitives.yaml)"),
        DeclareLaunchArgument("viz", default_value="true",
                              description="start s2l_viz, the live view for Foxglove"),
        DeclareLaunchArgument("viz_port", default_value="8765",
                              description="s2l_viz's WebSocket port (ws://localhost:8765); "
                                          "a second rig in the same machine needs another"),
        *graph_actions("sim_graph"),
    ])

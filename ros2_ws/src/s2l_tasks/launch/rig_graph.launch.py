"""ros2 launch entry for config/rig_graph.yaml: the live graph on the real rig (Maestro, NI 9205, camera).

    ros2 launch s2l_tasks rig_graph.launch.py --show-args
    ros2 launch s2l_tasks rig_graph.launch.py readout:=readouts/bar60.npz namespace:=/rig2

The same description the project's runner starts (`s2l-graph rig_graph name:=value`), with the same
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
        DeclareLaunchArgument("maestro_port", default_value="/dev/ttyACM0",
                              description="the Maestro's command port"),
        DeclareLaunchArgument("daq_device", default_value="cDAQ1Mod1",
                              description="NI-DAQmx device name of the NI 9205 module"),
        DeclareLaunchArgument("daq_channels", default_value="ai0:11",
                              description="analog input channels (range ai0:11 or list ai0,ai3)"),
        DeclareLaunchArgument("camera", default_value="false",
                              description="start camera_tracker (camera-tracked arm)"),
        DeclareLaunchArgument("camera_source", default_value="0",
                              description="camera_tracker's source: a camera device index or a video file"),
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
        DeclareLaunchArgument("bag_dir", default_value="bags",
                              description="recorder output folder (a new recording folder in it per run)"),
        DeclareLaunchArgument("primitives", default_value="",
                              description="motion primitives YAML (empty: the package's config/primitives.yaml)"),
        DeclareLaunchArgument("viz", default_value="true",
                              description="start s2l_viz, the live view for Foxglove"),
        DeclareLaunchArgument("viz_host", default_value="127.0.0.1",
                              description="s2l_viz's listening address (0.0.0.0 to open it from another computer)"),
        DeclareLaunchArgument("viz_port", default_value="8765",
                              description="s2l_viz's WebSocket port"),
        *graph_actions("rig_graph"),
    ])

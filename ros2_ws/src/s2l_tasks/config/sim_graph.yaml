# The live shake-to-learn graph on the simulated rig: one description for the project's runner
# (`s2l-graph sim_graph name:=value ...`, used by `make demo`) and for ros2 launch on a full ROS
# install (`ros2 launch s2l_tasks sim_graph.launch.py name:=value`; that file declares the same
# arguments, kept equal by tests/tasks/test_launch_args.py). `--show-args` lists them.
#
# The real rig runs the same graph with daq_driver (and a real camera) instead of rig_sim:
# see config/rig_graph.yaml.
#
# The camera: with camera:=true rig_sim tracks each rendered frame itself (track_markers: the
# OpenCV tracker camera_tracker runs, in rig_sim's process) and is the one publisher of
# camera/markers, so no frame is lost between the renderer and the tracker. camera_tracker is
# the node for a real camera or a video (rig_graph.yaml) and for images on a topic.
arguments:
  namespace:
    default: /s2l
    description: "ROS namespace of every node: its topics, services and actions are <namespace>/... (a second rig in the same DDS domain: /rig2)"
  clock_topic:
    default: /clock
    description: "the simulation clock's topic, remapped for every node (a second simulated rig in the same domain needs its own, e.g. /rig2/clock)"
  arm:
    default: bending
    description: "arm variant: bending (4 modules, 12 gauges) | camera (3 modules, 19 markers)"
  container:
    default: bar
    description: "container held by the gripper: bar | cross"
  payload_mass_g:
    default: 60.0
    description: "hidden payload mass [g]"
  payload_position:
    default: "+4"
    description: "bar: offset o of the payload from the bar centre (-4..+4); cross: coor1..coor4"
  seed:
    default: 7
    description: "the simulated rig's random draw (grasp, impulse and gauge variability)"
  rate_factor:
    default: 1.0
    description: "simulation speed: 1 = real time, 2 = twice as fast"
  render:
    default: "auto"
    description: "rendered camera frames: auto | on | off"
  camera:
    default: false
    description: "markers from the rendered frames: rig_sim tracks every frame in its process and publishes camera/markers (needs rendering)"
  readout:
    default: ""
    description: "readout model file for inference_node (empty: none; load one with inference/load_readout)"
  candidates:
    default: ""
    description: "comma-separated candidate labels, e.g. \"-3,+3\" (empty: all of the readout's)"
  ood_action:
    default: reject
    description: "a window the readout flags out of distribution: reject (no label) | warn (estimate + flag)"
  online_update:
    default: false
    description: "labelled trials (CollectTrials) update the live readout (Readout.update, the exact refit; docs/inference_node.md)"
  online_update_dir:
    default: ""
    description: "folder inference_node saves each online update to (<model>.update<N>.npz; empty: in memory only)"
  max_shakes:
    default: 1
    description: "re-shake when unsure: the most shakes per regrasp decision (1 = the paper's single shot; a calibrated readout re-grasps and shakes again while its confidence is below 1 - reshake_error_rate)"
  reshake_error_rate:
    default: 0.1
    description: "the accepted share of wrong decisions that sets the re-shake's confidence threshold (1 - it)"
  bag_dir:
    default: out/bags
    description: "recorder output folder (a new recording folder in it per run)"
  bag_path:
    default: ""
    description: "or the exact recording folder (must not exist)"
  maestro_port:
    default: /tmp/s2l_rig_sim/maestro
    description: "path of the simulated Maestro's pseudo-terminal (one per rig)"
  primitives:
    default: ""
    description: "motion primitives YAML (empty: the package's config/primitives.yaml)"
  viz:
    default: true
    description: "start s2l_viz, the live view for Foxglove"
  viz_port:
    default: 8765
    description: "s2l_viz's WebSocket port (ws://localhost:8765); a second rig in the same machine needs another"

namespace: $(arg namespace)
remappings:
  /clock: $(arg clock_topic)

nodes:
  - name: rig_sim
    package: s2l_drivers
    executable: rig_sim
    required: true
    parameters:
      arm: $(arg arm)
      container: $(arg container)
      payload_mass_g: $(arg payload_mass_g)
      payload_position: $(arg payload_position)
      seed: $(arg seed)
      rate_factor: $(arg rate_factor)
      render: $(arg render)
      track_markers: $(arg camera)
      maestro_port: $(arg maestro_port)

  - name: servo_driver
    package: s2l_drivers
    executable: servo_driver
    required: true
    parameters:
      port: $(arg maestro_port)
      use_sim_time: true

  - name: inference_node
    package: s2l_inference
    executable: inference_node
    required: true
    parameters:
      readout: $(arg readout)
      candidates: $(arg candidates)
      ood_action: $(arg ood_action)
      online_update: $(arg online_update)
      online_update_dir: $(arg online_update_dir)
      use_sim_time: true

  - name: sequencer_node
    package: s2l_tasks
    executable: sequencer_node
    required: true
    parameters:
      primitives: $(arg primitives)
      max_shakes: $(arg max_shakes)
      reshake_error_rate: $(arg reshake_error_rate)
      use_sim_time: true

  - name: recorder
    package: s2l_tasks
    executable: recorder
    required: true
    parameters:
      output_dir: $(arg bag_dir)
      bag_path: $(arg bag_path)
      use_sim_time: true

  - name: s2l_viz
    package: s2l_tasks
    executable: s2l_viz
    condition: $(arg viz)
    parameters:
      port: $(arg viz_port)
      use_sim_time: true

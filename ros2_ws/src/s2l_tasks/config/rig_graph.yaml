# The live shake-to-learn graph on the real rig: Maestro servo board over USB serial, NI 9205
# bending gauges (cDAQ-9178) and, for the camera-tracked arm, a camera. Same nodes downstream
# of the drivers as config/sim_graph.yaml; wall-clock time (no /clock).
#
#   s2l-graph rig_graph readout:=readouts/bar60_pm3.npz
#   ros2 launch s2l_tasks rig_graph.launch.py readout:=...      (--show-args lists the arguments)
arguments:
  namespace:
    default: /s2l
    description: "ROS namespace of every node: its topics, services and actions are <namespace>/... (a second rig in the same DDS domain: /rig2)"
  maestro_port:
    default: /dev/ttyACM0
    description: "the Maestro's command port"
  daq_device:
    default: cDAQ1Mod1
    description: "NI-DAQmx device name of the NI 9205 module"
  daq_channels:
    default: "ai0:11"
    description: "analog input channels (range ai0:11 or list ai0,ai3)"
  camera:
    default: false
    description: "start camera_tracker (camera-tracked arm)"
  camera_source:
    default: "0"
    description: "camera_tracker's source: a camera device index or a video file"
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
    default: bags
    description: "recorder output folder (a new recording folder in it per run)"
  primitives:
    default: ""
    description: "motion primitives YAML (empty: the package's config/primitives.yaml)"
  viz:
    default: true
    description: "start s2l_viz, the live view for Foxglove"
  viz_host:
    default: 127.0.0.1
    description: "s2l_viz's listening address (0.0.0.0 to open it from another computer)"
  viz_port:
    default: 8765
    description: "s2l_viz's WebSocket port"

namespace: $(arg namespace)

nodes:
  - name: servo_driver
    package: s2l_drivers
    executable: servo_driver
    required: true
    parameters:
      port: $(arg maestro_port)

  - name: daq_driver
    package: s2l_drivers
    executable: daq_driver
    required: true
    parameters:
      device: $(arg daq_device)
      channels: $(arg daq_channels)

  - name: camera_tracker
    package: s2l_drivers
    executable: camera_tracker
    condition: $(arg camera)
    parameters:
      source: $(arg camera_source)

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

  - name: sequencer_node
    package: s2l_tasks
    executable: sequencer_node
    required: true
    parameters:
      primitives: $(arg primitives)
      max_shakes: $(arg max_shakes)
      reshake_error_rate: $(arg reshake_error_rate)

  - name: recorder
    package: s2l_tasks
    executable: recorder
    required: true
    parameters:
      output_dir: $(arg bag_dir)

  - name: s2l_viz
    package: s2l_tasks
    executable: s2l_viz
    condition: $(arg viz)
    parameters:
      host: $(arg viz_host)
      port: $(arg viz_port)
      gauge_channels: $(arg daq_channels)

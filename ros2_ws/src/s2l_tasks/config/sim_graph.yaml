# The live shake-to-learn graph on the simulated rig: one description for the project's runner
# (`s2l-graph sim_graph name:=value ...`, used by `make demo`) and for ros2 launch on a full ROS
# install (`ros2 launch s2l_tasks s2l_graph.launch.py graph:=sim_graph name:=value`).
#
# The real rig runs the same graph with daq_driver (and a real camera) instead of rig_sim:
# see config/rig_graph.yaml.
arguments:
  arm: bending                 # bending (4 modules, 12 gauges) | camera (3 modules, 19 markers)
  container: bar               # bar | cross
  payload_mass_g: 60.0
  payload_position: "+4"       # bar: offset o of the payload from the bar centre; cross: coor1..coor4
  seed: 7
  rate_factor: 1.0             # simulation speed: 1 = real time, 2 = twice as fast
  render: "auto"               # rendered camera frames: auto | on | off
  camera: false                # start camera_tracker on the rendered frames
  readout: ""                  # readout model file for inference_node
  candidates: ""               # comma-separated candidate labels, e.g. "-3,+3" (empty: all of the readout's)
  bag_dir: out/bags            # recorder output folder (a new recording folder in it per run)
  bag_path: ""                 # or the exact recording folder (must not exist)
  maestro_port: /tmp/s2l_rig_sim/maestro
  primitives: ""               # motion primitives (empty: the package's config/primitives.yaml)
  viz: true                    # start s2l_viz, the live view for Foxglove
  viz_port: 8765               # its WebSocket port (ws://localhost:8765)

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
      maestro_port: $(arg maestro_port)

  - name: servo_driver
    package: s2l_drivers
    executable: servo_driver
    required: true
    parameters:
      port: $(arg maestro_port)
      use_sim_time: true

  - name: camera_tracker
    package: s2l_drivers
    executable: camera_tracker
    condition: $(arg camera)
    parameters:
      source: topic
      use_sim_time: true

  - name: inference_node
    package: s2l_inference
    executable: inference_node
    required: true
    parameters:
      readout: $(arg readout)
      candidates: $(arg candidates)
      use_sim_time: true

  - name: sequencer_node
    package: s2l_tasks
    executable: sequencer_node
    required: true
    parameters:
      primitives: $(arg primitives)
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

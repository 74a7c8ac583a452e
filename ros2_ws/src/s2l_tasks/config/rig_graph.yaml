# The live shake-to-learn graph on the real rig: Maestro servo board over USB serial, NI 9205
# bending gauges (cDAQ-9178) and, for the camera-tracked arm, a camera. Same nodes downstream
# of the drivers as config/sim_graph.yaml; wall-clock time (no /clock).
#
#   s2l-graph rig_graph readout:=readouts/bar60_pm3.npz
#   ros2 launch s2l_tasks s2l_graph.launch.py graph:=rig_graph readout:=...
arguments:
  maestro_port: /dev/ttyACM0   # the Maestro's command port
  daq_device: cDAQ1Mod1
  daq_channels: "ai0:11"
  camera: false                # start camera_tracker (camera-tracked arm)
  camera_source: "0"           # device index or video file
  readout: ""
  candidates: ""
  bag_dir: bags
  primitives: ""
  viz: true                    # start s2l_viz, the live view for Foxglove
  viz_host: 127.0.0.1          # 0.0.0.0 to open it from another computer
  viz_port: 8765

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

  - name: sequencer_node
    package: s2l_tasks
    executable: sequencer_node
    required: true
    parameters:
      primitives: $(arg primitives)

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

generator: s2l_drivers.sim (s2l-sim generate)
seed: 4042
container: cross
n_trials: 80
trials:
- index: 0
  trial_id: 20261201T000000-0000
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 1
  trial_id: 20261201T000000-0001
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 2
  trial_id: 20261201T000000-0002
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 3
  trial_id: 20261201T000000-0003
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 4
  trial_id: 20261201T000000-0004
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 5
  trial_id: 20261201T000000-0005
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 6
  trial_id: 20261201T000000-0006
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 7
  trial_id: 20261201T000000-0007
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 8
  trial_id: 20261201T000000-0008
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 9
  trial_id: 20261201T000000-0009
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 10
  trial_id: 20261201T000000-0010
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 11
  trial_id: 20261201T000000-0011
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 12
  trial_id: 20261201T000000-0012
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 13
  trial_id: 20261201T000000-0013
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 14
  trial_id: 20261201T000000-0014
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 15
  trial_id: 20261201T000000-0015
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 16
  trial_id: 20261201T000000-0016
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 17
  trial_id: 20261201T000000-0017
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 18
  trial_id: 20261201T000000-0018
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 19
  trial_id: 20261201T000000-0019
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 20
  trial_id: 20261201T000000-0020
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 21
  trial_id: 20261201T000000-0021
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 22
  trial_id: 20261201T000000-0022
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 23
  trial_id: 20261201T000000-0023
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 24
  trial_id: 20261201T000000-0024
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 25
  trial_id: 20261201T000000-0025
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 26
  trial_id: 20261201T000000-0026
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 27
  trial_id: 20261201T000000-0027
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 28
  trial_id: 20261201T000000-0028
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 29
  trial_id: 20261201T000000-0029
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 30
  trial_id: 20261201T000000-0030
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 31
  trial_id: 20261201T000000-0031
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 32
  trial_id: 20261201T000000-0032
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 33
  trial_id: 20261201T000000-0033
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 34
  trial_id: 20261201T000000-0034
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 35
  trial_id: 20261201T000000-0035
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 36
  trial_id: 20261201T000000-0036
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 37
  trial_id: 20261201T000000-0037
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 38
  trial_id: 20261201T000000-0038
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 39
  trial_id: 20261201T000000-0039
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 40
  trial_id: 20261201T000000-0040
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 41
  trial_id: 20261201T000000-0041
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 42
  trial_id: 20261201T000000-0042
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 43
  trial_id: 20261201T000000-0043
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 44
  trial_id: 20261201T000000-0044
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 45
  trial_id: 20261201T000000-0045
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 46
  trial_id: 20261201T000000-0046
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 47
  trial_id: 20261201T000000-0047
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 48
  trial_id: 20261201T000000-0048
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 49
  trial_id: 20261201T000000-0049
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 50
  trial_id: 20261201T000000-0050
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 51
  trial_id: 20261201T000000-0051
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 52
  trial_id: 20261201T000000-0052
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 53
  trial_id: 20261201T000000-0053
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 54
  trial_id: 20261201T000000-0054
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 55
  trial_id: 20261201T000000-0055
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 56
  trial_id: 20261201T000000-0056
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 57
  trial_id: 20261201T000000-0057
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 58
  trial_id: 20261201T000000-0058
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 59
  trial_id: 20261201T000000-0059
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 60
  trial_id: 20261201T000000-0060
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 61
  trial_id: 20261201T000000-0061
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 62
  trial_id: 20261201T000000-0062
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 63
  trial_id: 20261201T000000-0063
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 64
  trial_id: 20261201T000000-0064
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 65
  trial_id: 20261201T000000-0065
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 66
  trial_id: 20261201T000000-0066
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 67
  trial_id: 20261201T000000-0067
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 68
  trial_id: 20261201T000000-0068
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 69
  trial_id: 20261201T000000-0069
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 70
  trial_id: 20261201T000000-0070
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 71
  trial_id: 20261201T000000-0071
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 72
  trial_id: 20261201T000000-0072
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 73
  trial_id: 20261201T000000-0073
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 74
  trial_id: 20261201T000000-0074
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 75
  trial_id: 20261201T000000-0075
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 76
  trial_id: 20261201T000000-0076
  label: coor1
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 77
  trial_id: 20261201T000000-0077
  label: coor2
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 78
  trial_id: 20261201T000000-0078
  label: coor3
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
- index: 79
  trial_id: 20261201T000000-0079
  label: coor4
  payload_mass_g: 40.0
  grasp_cell: 0.0
  radius: outer
params:
  arm_variant: bending
  arm:
    n_modules: 4
    module_length: 0.065
    module_radius: 0.028
    module_mass: 0.03
    bend_stiffness: 0.55
    torsion_stiffness: 1.6
    bend_damping: 0.00015
    torsion_damping: 0.00015
    drag_rate: 0.114297
    mount_length: 0.025
    mount_mass: 0.02
    shake_axis_deg: 60.0
    gripper_length: 0.045
    gripper_mass: 0.045
    jaw_mass: 0.006
    jaw_travel: 0.018
    grasp_pitch_stiffness: 0.0432469
    grasp_roll_stiffness: 0.08
    grasp_damping: 0.0003
    grasp_drop: 0.012
    shake_kp: 30.0
    shake_torque: 1.1
    shake_armature: 0.0027
    shake_speed: 6.2
    bend_speed: 6.2
    bend_horn_radius: 0.025
    tendon_kp: 400.0
    tendon_force: 15.0
    tendon_anchor_x: 0.09
    tendon_slack: 0.015
    gripper_speed: 10.5
    gripper_closed_angle: 1.2
    jaw_kp: 60.0
    creep_fraction: 4.8698
    creep_tau_s: 10.0
    creep_modules: 2
    creep_armature: 0.008
  container:
    cross_mass: 0.03
    cross_arm_length: 0.07
    cross_outer_radius: 0.06
    cross_near_radius: 0.03
    bar_mass: 0.0124865
    bar_cells: 9
    bar_cell_pitch: 0.02
    payload_radius: 0.008
  gauges:
    rate_hz: 1000.0
    angles_deg:
    - 90.0
    - 210.0
    - 330.0
    gain_v: 60.0
    gain_spread: 0.05
    offset_v: 0.0
    offset_spread_v: 1.0
    nonlinearity: 0.05
    nonlin_ref: 0.05
    torsion_coupling: 0.08
    range_v: 10.0
    bits: 16
    noise_v: 0.004
  camera:
    rate_hz: 30.0
    width: 640
    height: 480
    fovy_deg: 40.0
    position:
    - 0.42
    - -0.62
    - -0.16
    target:
    - 0.0
    - 0.0
    - -0.19
    n_markers: 19
    marker_radius: 0.0045
    pixel_noise_px: 0.25
  timing:
    timestep: 0.001
    physics_dt: 0.002
    rest_s: 0.08
    impulse_s: 0.2
    ringdown_s: 6.0
    tail_s: 0.02
    window_delay_s: 0.0
    window_s: 6.0
    impulse_amplitude_deg: 14.0
    impulse_out_fraction: 0.35
    load_age_s: 1.0
    lift_s: 0.4
  variability:
    build_stiffness_spread: 0.06
    build_grasp_spread: 0.05
    impulse_amplitude_rel: 0.0580251
    impulse_latency_max_s: 0.02
    impulse_duration_jitter_s: 0.004
    trial_stiffness_rel: 0.01
    grasp_position_jitter: 0.0003
    cross_grasp_position_jitter: 0.00550043
    container_yaw_jitter_deg: 3.3117
    residual_angle_rad: 0.0018
    residual_rate_rad_s: 0.018
    gauge_offset_v: 0.341124
    gauge_common_offset_v: 0.015
    gauge_drift_v_per_s: 0.000833207
    gauge_gain_rel: 0.00359916
    camera_shift_px: 1.36459
    camera_marker_offset_px: 0.06
    camera_drift_px_per_s: 0.1
    camera_outlier_prob: 0.08
    camera_outlier_px: 8.27588
    gauge_outlier_prob: 0.0
    gauge_outlier_v: 1.0
    load_age_jitter_s: 0.0352273
  drift:
    session_h: 0.0
    stiffness_loss_max: 0.15
    stiffness_loss_tau_h: 3.0
    gauge_zero_v_per_h: 0.06
    remount_at_h: 5.0
    remount_channel: 4
    remount_gain: 0.8
    remount_offset_v: 0.4
  epoch_ns: 1796083200000000000
  regrasp_cells: 2.0
  rig_seed: 20261201

# Calibrated defaults of the simulated rig, written by
#   s2l-sim calibrate --fit --seed-sets 1 2 3 4 5 6 7 8 9 10 --budget 4 --record docs/calibration/fit-slow-creep-camera-2026-12-15.jsonl --only variability.camera_marker_offset_px --write --start variability.gauge_offset_v=0.341124 variability.cross_grasp_position_jitter=0.00550043 arm.creep_fraction=4.8698 arm.creep_tau_s=10 variability.residual_angle_rad=0.0018 variability.gauge_drift_v_per_s=0.000833207 arm.drag_rate=0.114297 variability.grasp_position_jitter=0.0003 variability.container_yaw_jitter_deg=3.3117 variability.camera_shift_px=1.36459 variability.camera_outlier_px=8.27588 variability.load_age_jitter_s=0.0352273 variability.gauge_gain_rel=0.00359916 variability.impulse_amplitude_rel=0.0580251 variability.camera_marker_offset_px=0.06
# on 2026-12-15: joint fit against the paper's target table
# (s2l_tasks/paper/targets.py) on tuning seed sets [1, 2, 3, 4, 5, 6, 7, 8, 9, 10] (dataset seeds >= 900000); loss 0.5507.
# SimParams.default() applies these over the dataclass defaults; docs/simulation.md
# explains every parameter and why its value is physical.
arm:
  creep_fraction: 4.8698
  creep_tau_s: 10.0
  drag_rate: 0.114297
  grasp_pitch_stiffness: 0.0432469
container:
  bar_mass: 0.0124865
variability:
  camera_marker_offset_px: 0.06
  camera_outlier_px: 8.27588
  camera_shift_px: 1.36459
  container_yaw_jitter_deg: 3.3117
  cross_grasp_position_jitter: 0.00550043
  gauge_drift_v_per_s: 0.000833207
  gauge_gain_rel: 0.00359916
  gauge_offset_v: 0.341124
  grasp_position_jitter: 0.0003
  impulse_amplitude_rel: 0.0580251
  load_age_jitter_s: 0.0352273
  residual_angle_rad: 0.0018
  residual_rate_rad_s: 0.018

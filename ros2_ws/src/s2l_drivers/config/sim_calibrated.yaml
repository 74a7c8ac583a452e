# Calibrated defaults of the simulated rig, written by
#   s2l-sim calibrate --fit --seed-sets 1 2 3 4 5 --budget 34 --record docs/calibration/fit-impulse-2026-12-15.jsonl --write --start variability.gauge_offset_v=0.347547 variability.cross_grasp_position_jitter=0.00505894 arm.creep_fraction=4.17705 arm.creep_tau_s=3.76014 variability.residual_angle_rad=0.00256611 variability.gauge_drift_v_per_s=0.000716528 arm.drag_rate=0.12079 variability.grasp_position_jitter=0.0003 variability.container_yaw_jitter_deg=2.14826 variability.camera_shift_px=1.30467 variability.camera_outlier_px=7.67672 variability.load_age_jitter_s=0.05 variability.gauge_gain_rel=0.003 variability.impulse_amplitude_rel=0.06
# on 2026-12-15: joint fit against the paper's target table
# (s2l_tasks/paper/targets.py) on tuning seed sets [1, 2, 3, 4, 5] (dataset seeds >= 900000); loss 1.002.
# SimParams.default() applies these over the dataclass defaults; docs/simulation.md
# explains every parameter and why its value is physical.
arm:
  creep_fraction: 4.3568
  creep_tau_s: 3.92412
  drag_rate: 0.114297
  grasp_pitch_stiffness: 0.0432197
container:
  bar_mass: 0.0124865
variability:
  camera_outlier_px: 8.27588
  camera_shift_px: 1.36459
  container_yaw_jitter_deg: 2.3217
  cross_grasp_position_jitter: 0.00550043
  gauge_drift_v_per_s: 0.000833207
  gauge_gain_rel: 0.00359916
  gauge_offset_v: 0.341124
  grasp_position_jitter: 0.0003
  impulse_amplitude_rel: 0.0580251
  load_age_jitter_s: 0.0352273
  residual_angle_rad: 0.00267648
  residual_rate_rad_s: 0.0267648

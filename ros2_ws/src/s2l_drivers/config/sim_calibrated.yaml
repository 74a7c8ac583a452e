# Calibrated defaults of the simulated rig, written by
#   s2l-sim calibrate --fit --seed-sets 1 2 3 4 5 --budget 30 --record docs/calibration/fit-dcmotor-2026-12-15.jsonl --write --start variability.gauge_offset_v=0.5 variability.cross_grasp_position_jitter=0.0065 arm.creep_fraction=4.526 arm.creep_tau_s=3.936 variability.residual_angle_rad=0.001 variability.gauge_drift_v_per_s=0.0005 arm.drag_rate=0.2 variability.grasp_position_jitter=0.0007 variability.container_yaw_jitter_deg=1.5 variability.camera_shift_px=1 variability.camera_outlier_px=5
# on 2026-12-15: joint fit against the paper's target table
# (s2l_tasks/paper/targets.py) on tuning seed sets [1, 2, 3, 4, 5] (dataset seeds >= 900000); loss 9.301.
# SimParams.default() applies these over the dataclass defaults; docs/simulation.md
# explains every parameter and why its value is physical.
arm:
  creep_fraction: 4.17705
  creep_tau_s: 3.76014
  drag_rate: 0.12079
  grasp_pitch_stiffness: 0.0420367
container:
  bar_mass: 0.0133007
variability:
  camera_outlier_px: 7.67672
  camera_shift_px: 1.30467
  container_yaw_jitter_deg: 2.14826
  cross_grasp_position_jitter: 0.00505894
  gauge_drift_v_per_s: 0.000716528
  gauge_offset_v: 0.347547
  grasp_position_jitter: 0.0003
  residual_angle_rad: 0.00193611
  residual_rate_rad_s: 0.0193611

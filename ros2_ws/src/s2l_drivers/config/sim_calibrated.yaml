# Calibrated defaults of the simulated rig, written by
#   s2l-sim calibrate --fit --seed-sets 1 2 3 --budget 12 --record out/calibration/record-lift.jsonl --write --start variability.gauge_offset_v=0.5 variability.cross_grasp_position_jitter=0.0065 arm.creep_fraction=3.5 arm.creep_tau_s=3.936 variability.residual_angle_rad=0.001 variability.gauge_drift_v_per_s=0.0005 arm.drag_rate=0.2 variability.grasp_position_jitter=0.0007 variability.container_yaw_jitter_deg=1.5 variability.camera_shift_px=1.0 variability.camera_outlier_px=5.0
# on 2026-12-15: joint fit against the paper's target table
# (sim/paper_targets.py) on tuning seed sets [1, 2, 3] (dataset seeds >= 900000); loss 11.97.
# SimParams.default() applies these over the dataclass defaults; docs/simulation.md
# explains every parameter and why its value is physical.
arm:
  creep_fraction: 4.526
  creep_tau_s: 3.936
  drag_rate: 0.2
  grasp_pitch_stiffness: 0.04418
container:
  bar_mass: 0.0141124
variability:
  camera_outlier_px: 5.0
  camera_shift_px: 1.0
  container_yaw_jitter_deg: 1.5
  cross_grasp_position_jitter: 0.0065
  gauge_drift_v_per_s: 0.0005
  gauge_offset_v: 0.5
  grasp_position_jitter: 0.0007
  residual_angle_rad: 0.001
  residual_rate_rad_s: 0.01

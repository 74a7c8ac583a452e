# Motion primitives of the grasp-shake-regrasp sequence (open loop, as in the paper, Sec. 3.3).
#
# A primitive is a list of waypoints: `t` is seconds from the primitive's start; servo angles are
# radians in the servo map's convention (s2l_drivers/config/servo_map.yaml): shake 0 = neutral,
# bend_left/bend_right 0 = tendon slack, gripper 0 = open .. 1.2 = closed. A waypoint that omits
# a servo leaves it where it is. servo_driver plays each primitive with its timing.
version: 1

primitives:
  standby:                        # arm straight and still, gripper open
    - {t: 1.0, shake: 0.0, bend_left: 0.0, bend_right: 0.0, gripper: 0.0}
  approach:                       # the container waits under the gripper: nothing to bend
    - {t: 0.5, bend_left: 0.0, bend_right: 0.0}
  grasp:                          # close the soft gripper (MG90S)
    - {t: 0.6, gripper: 1.2}
  lift:                           # straighten the arm (the shake follows ~1 s after the grasp,
    - {t: 0.4, bend_left: 0.0, bend_right: 0.0}   # the grasp-to-shake time the simulated rig's
                                  # trials assume: timing.load_age_s, as the creases still creep)
  shake:                          # THE fixed impulse: +14 deg for 70 ms, back to 0, hold (0.20 s)
    # (trajectories are stamped 50 ms ahead; servo_driver holds until the stamp, so the
    # impulse starts exactly at SHAKE_START)
    - {t: 0.0, shake: 0.2443}
    - {t: 0.07, shake: 0.2443}
    - {t: 0.0701, shake: 0.0}
    - {t: 0.20, shake: 0.0}
  release:                        # open the gripper: the container is set down
    - {t: 0.8, gripper: 0.0}
  regrasp:                        # close again at the new place
    - {t: 0.8, gripper: 1.2}

# Bend toward the inferred COM before the regrasp, per inferred bar offset o (cells): the
# gripper moves 2 cells toward the heavy side for |o| >= 3 and 1 cell for |o| <= 2 (o = 0: stay).
# The side-servo angle that moves the gripper by n cells is `s2l-sim regrasp-table` (default rig:
# 1 cell = 0.8771 rad, 2 cells = 1.1628 rad: the first 0.6 rad take up the tendon's 15 mm slack;
# more than about 3.1 cells is beyond the servo map's range).
# The bend happens with the gripper open (after RELEASE); REGRASP closes it there and LIFT
# straightens the arm again.
reposition:
  "-4": [{t: 1.5, bend_left: 1.1628, bend_right: 0.0}]
  "-3": [{t: 1.5, bend_left: 1.1628, bend_right: 0.0}]
  "-2": [{t: 1.5, bend_left: 0.8771, bend_right: 0.0}]
  "-1": [{t: 1.5, bend_left: 0.8771, bend_right: 0.0}]
  "0":  [{t: 1.5, bend_left: 0.0, bend_right: 0.0}]
  "+1": [{t: 1.5, bend_left: 0.0, bend_right: 0.8771}]
  "+2": [{t: 1.5, bend_left: 0.0, bend_right: 0.8771}]
  "+3": [{t: 1.5, bend_left: 0.0, bend_right: 1.1628}]
  "+4": [{t: 1.5, bend_left: 0.0, bend_right: 1.1628}]
  # the cross is regrasped where it is (the paper regrasps only the bar)
  coor1: [{t: 0.5, bend_left: 0.0, bend_right: 0.0}]
  coor2: [{t: 0.5, bend_left: 0.0, bend_right: 0.0}]
  coor3: [{t: 0.5, bend_left: 0.0, bend_right: 0.0}]
  coor4: [{t: 0.5, bend_left: 0.0, bend_right: 0.0}]

settle_s: 0.25                    # wait after each motion before the next state [s]
ringdown_s: 3.0                   # RINGDOWN lasts this long after SHAKE_END (the readout window) [s]
# extra wait after the last LIFT before the tilt after the regrasp is read [s]: 3.5 s reads it
# about 4.3 s after its grasp, as the tilt before is read (end of the ringdown): the creases
# still creep toward the static tilt for several seconds, so the same time makes the two comparable
final_settle_s: 3.5

timeouts:                         # every state has one [s]; on expiry -> ABORT (safe hold)
  STANDBY: 5.0
  APPROACH: 5.0
  GRASP: 5.0
  LIFT: 6.0
  SHAKE: 3.0
  RINGDOWN: 8.0
  INFER: 10.0
  RELEASE: 5.0
  REPOSITION: 6.0
  REGRASP: 5.0

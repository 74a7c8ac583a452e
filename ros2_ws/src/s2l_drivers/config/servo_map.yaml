# Servo map of the rig's Maestro board: servo name -> channel, pulse limits, angle range.
#
# Angles are radians, mapped linearly: min_angle <-> min_us, max_angle <-> max_us. The driver
# never sends a pulse outside [min_us, max_us] (it clamps and warns). neutral_us is where the
# servo is sent at start-up ("hold") and after an abort. speed/accel are Maestro units
# (0.25 us per 10 ms; 0.25 us per 10 ms per 80 ms), 0 = unlimited.
servos:
  shake:        # top-mounted MG996R: the fixed impulse that shakes the arm
    channel: 0
    min_us: 1000
    max_us: 2000
    min_angle: -0.7854
    max_angle: 0.7854
    neutral_us: 1500
    speed: 0
    accel: 0
  bend_left:    # side MG996R pulling the left Kevlar tendon
    channel: 1
    min_us: 1000
    max_us: 2000
    min_angle: 0.0
    max_angle: 1.5708
    neutral_us: 1000
    speed: 0
    accel: 0
  bend_right:   # side MG996R pulling the right Kevlar tendon
    channel: 2
    min_us: 1000
    max_us: 2000
    min_angle: 0.0
    max_angle: 1.5708
    neutral_us: 1000
    speed: 0
    accel: 0
  gripper:      # MG90S closing the soft gripper: 0 = open, max = closed
    channel: 3
    min_us: 1100
    max_us: 1900
    min_angle: 0.0
    max_angle: 1.2
    neutral_us: 1100
    speed: 0
    accel: 0

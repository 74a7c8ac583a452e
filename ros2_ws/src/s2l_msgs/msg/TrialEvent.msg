# A milestone of one shake-to-learn trial, published by the sequencer on /s2l/trial/events.
#
# header.stamp  time of the event on the same clock as the sensor streams (sim time under
#               use_sim_time). For SHAKE_END this is the moment the impulse profile finished,
#               from which the ringdown window starts (plus the configured delay).

uint8 SHAKE_START = 0
uint8 SHAKE_END = 1
uint8 WINDOW_END = 2
uint8 ABORTED = 3

std_msgs/Header header

# Unique id of the trial, e.g. "20261214T101500-0003". All events of one trial share it.
string trial_id

# One of the constants above.
uint8 kind

# Container grasped in the trial: "cross", "bar", or empty when unknown.
string container

# Hidden payload mass [g]; NaN when unknown.
float32 payload_mass_g

# Ground-truth position label when known (labelled training trials): "coor1".."coor4" for the
# cross, "-4".."+4" for the bar (offset o of the payload cell from the grasp point, in cells,
# sign included, e.g. "+3", "-2", "0"). Empty otherwise.
string label

# Free text, e.g. the reason for ABORTED.
string detail

# Ground truth from the simulated rig, on /s2l/sim/truth (only the simulator publishes it).

std_msgs/Header header

# Scenario: "cross" or "bar"; payload mass [g]; true position label (as in TrialEvent.label).
string container
float32 payload_mass_g
string label

# Object centre of mass (container + payload) in the world frame [m]: z up, x along the bar's
# long axis at rest, origin at the arm's mount point on the frame.
geometry_msgs/Point com_world

# Tilt of the container's long axis from horizontal [deg], positive when its +x end is lower.
float32 tilt_deg

# Where the gripper holds the bar, as an offset from the bar's geometric centre [cells];
# the payload offset from the grasp point is o = payload_cell - grasp_cell.
float32 grasp_cell

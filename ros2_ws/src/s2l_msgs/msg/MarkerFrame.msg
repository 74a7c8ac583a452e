# Tracked marker positions in one camera frame.
#
# Topic: /s2l/camera/markers (30 Hz on the rig).
#
# header.stamp    exposure time of the frame (sim time under use_sim_time).
# header.frame_id the camera's optical frame, e.g. "camera_optical".

std_msgs/Header header

# Frame counter since the source was opened (0-based); a jump means dropped frames.
uint64 frame_index

# Stable marker ids, fixed for a stream: assigned once from a reference frame, ordered top to
# bottom of the image ("m00" is the highest marker), e.g. 19 ids for the three-module arm.
string[] marker_ids

# Pixel coordinates, image convention (origin top-left, x right, y down), interleaved:
# xy[2*j], xy[2*j+1] are x, y of marker_ids[j]. len(xy) == 2 * len(marker_ids).
# An occluded or lost marker has visible[j] == false and NaN coordinates.
float32[] xy

# visible[j] is false when marker j was not found in this frame (never a guessed position).
bool[] visible

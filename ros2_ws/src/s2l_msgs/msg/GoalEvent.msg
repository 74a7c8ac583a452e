# A goal of one of the sequencer's actions (s2l_msgs/action/Regrasp, s2l_msgs/action/CollectTrials)
# as its action server handled it: accepted, rejected, or finished with its result. Published by
# sequencer_node on /s2l/task/goals (latched), so that a recording holds every goal and its result
# next to the actions' own <action>/_action/feedback and <action>/_action/status topics (which carry
# the same goal_id). ROS 2 Jazzy cannot record an action's goals and results (they are services).
#
# header.stamp     when the server accepted, rejected or finished the goal (node clock: sim time
#                  under use_sim_time). header.frame_id is empty (not spatial).

std_msgs/Header header

# The action's fully qualified name as served, e.g. "/s2l/regrasp".
string action

# The goal's id, as in the action's _action/status and _action/feedback messages. All zero for a
# REJECTED goal (the server decides before it assigns the goal to a handle).
unique_identifier_msgs/UUID goal_id

uint8 ACCEPTED=0
uint8 REJECTED=1
uint8 FINISHED=2
uint8 kind

# The goal's action_msgs/GoalStatus status: STATUS_ACCEPTED (1) when ACCEPTED, STATUS_UNKNOWN (0)
# when REJECTED, and STATUS_SUCCEEDED (4), STATUS_CANCELED (5) or STATUS_ABORTED (6) when FINISHED.
int8 status

# The goal's fields in YAML flow style, as `ros2 action send_goal` takes them, e.g.
# "{container: bar}".
string goal

# FINISHED: the result's fields in YAML flow style, e.g. "{success: true, label: '+4', ...}";
# empty otherwise.
string result

# Why a goal was rejected or ended as it did (the result's message), e.g. "busy in SHAKE".
string detail

# State of the grasp-shake-regrasp sequencer, published on /s2l/task/state at every transition
# (and periodically while a state lasts).

std_msgs/Header header

# State name: STANDBY, APPROACH, GRASP, LIFT, SHAKE, RINGDOWN, INFER, RELEASE, REPOSITION,
# REGRASP, DONE, ABORT.
string state

# Trial the state belongs to; empty outside a trial.
string trial_id

# Human-readable detail, e.g. "inferred +4 (margin 0.83)" or an abort reason.
string detail

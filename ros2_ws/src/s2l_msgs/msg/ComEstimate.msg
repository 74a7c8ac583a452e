# The decoded centre-of-mass estimate for one trial, published by inference_node on
# /s2l/com/estimate once the ringdown window is complete (or with status != "ok" when not).
#
# header.stamp  time of the LAST sample of the ringdown window.

std_msgs/Header header

string trial_id

# Id of the readout that produced the estimate (ReadoutModel.model_id in the model file).
string model_id

# Sensing stream(s) the readout used: "bending", "camera", or "bending+camera".
string sensing

# Readout representation: "raw" (frame-averaged) or "summary" (dynamic summary xi).
string representation

# The readout output y_bar (length k, the target dimension; k = 2 for cross and bar targets).
# For the bar, output[0] is the offset o in cells (positive toward the container's +x end).
float32[] output

# Nearest target label among the candidates (e.g. "coor2", "+3"). Empty when status != "ok".
string label

# output[0] for the bar: the continuous offset estimate [cells]; NaN for the cross.
float32 offset

# Candidate targets considered for nearest-target decoding and the Euclidean distance from
# output to each, in the same order.
string[] target_labels
float32[] target_distances

# Second-nearest minus nearest distance (>= 0); larger = more confident. NaN when fewer than
# two candidates.
float32 margin

# Time spent computing features + readout [ms], excluding waiting for samples.
float32 compute_ms

# Calibrated confidence, from a readout calibrated by s2l-train (docs/readout.md, Confidence);
# NaN / empty for a readout without a calibration.
# confidence: 1 - the conformal p-value of the runner-up target, i.e. the highest coverage level
#   at which the prediction set is the decoded label alone (in [0, 1); 1 with one candidate).
# prediction_set: the candidates within the conformal threshold at prediction_level (a set that
#   holds the true target with probability >= prediction_level; it may be empty).
float32 confidence
float32 prediction_level
string[] prediction_set

# The conformal p-value of each candidate target, in the order of target_labels: the share of the
# calibration's held-out trials at least as far from their true target as this target is from
# output. The evidence the sequencer's re-shake fuses (Fisher's combination, docs/readout.md).
# Empty for a readout without a calibration.
float32[] target_p_values

# Out-of-distribution score of the window (RMS Mahalanobis distance of its dynamic summary to the
# training windows, in training standard deviations) and the readout's threshold for it. Above
# the threshold the status is "ood: ..." and there is no label. NaN without a calibration.
float32 ood_score
float32 ood_threshold

# The window length the estimate decodes [s], and whether it is a provisional estimate of a
# shorter window while the trial's window still grows (inference_node anytime_readouts); false for
# the trial's one final estimate (and in every message recorded before this field existed).
float32 window_s
bool provisional

# "ok", or the reason there is no estimate, e.g. "gap: 40 samples lost at index 1234",
# "nan in window", "saturated: gauge_m2_b", "channels do not match readout: ...",
# "ood: score 4.1 > threshold 1.8 ...".
string status

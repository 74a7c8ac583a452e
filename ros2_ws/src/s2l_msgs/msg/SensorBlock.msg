# A block of consecutive samples from a multichannel analog acquisition (the bending gauges).
#
# Topic: /s2l/bending/raw. One block per message (default 20 samples = 20 ms at 1 kHz); never one
# message per sample.
#
# header.stamp    acquisition time of the FIRST sample of the block (sim time under use_sim_time).
#                 Sample k of the block was acquired at stamp + k / sample_rate_hz.
# header.frame_id the acquiring device, e.g. "cDAQ1Mod1" or "rig_sim".

std_msgs/Header header

# Channel names in column order, e.g. ["gauge_m1_a", "gauge_m1_b", ...]. Constant for a stream.
string[] channel_names

# Nominal sample rate of the acquisition [Hz].
float64 sample_rate_hz

# Index of the first sample of this block, counted from the start of the acquisition (0-based).
# Consecutive blocks satisfy next.first_sample_index == this.first_sample_index + num_samples;
# a jump means samples were lost (e.g. a DAQ buffer overflow and task restart).
uint64 first_sample_index

# Number of samples (rows) in this block.
uint32 num_samples

# Samples, sample-major: data[s * len(channel_names) + c] is sample s of channel c.
# len(data) == num_samples * len(channel_names).
float32[] data

# Physical unit of data, e.g. "V".
string unit

# One block of a uniformly sampled signal (never one message per sample).
# Sample i applies at start_time_ns + i / sample_rate_hz.

std_msgs/Header header            # stamp: end of the block; frame_id names the sensor
int64 start_time_ns               # time of the first sample [ns], same clock as the stamp
float64 sample_rate_hz            # sample rate [Hz]
uint64 sequence                   # block counter
string quantity                   # what is sampled, e.g. "engine_displacement"
string unit                       # SI unit of data, e.g. "m", "N"
float64[] data                    # the samples [unit]

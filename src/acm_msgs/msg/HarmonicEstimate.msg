# Engine-order harmonics of the chassis force the ACM must cancel, as estimated
# from crank and cam pulses through the gain map (paper Section 5).
#
# Phase convention: the force at a time t near header.stamp is
#   F(t) = sum_k amplitude_n[k] * cos(order[k] * theta(t) + phase_rad[k])
# where theta(t) is the 720-deg cycle crank angle [rad], 0 at cylinder-1 TDC of
# the cycle, extrapolated from crank_angle_rad and engine_speed_rad_s at the stamp.
# Referencing the phase to crank angle instead of time keeps it valid across the
# pipeline latency.

uint8 STATUS_OK = 0
uint8 STATUS_NO_SIGNAL = 1        # no pulses (or stale pulses)
uint8 STATUS_SYNCING = 2          # searching the tooth-wheel gap or the cam edge
uint8 STATUS_FAULT = 3            # tooth count or timing inconsistent; resynchronising
uint8 STATUS_OUT_OF_RANGE = 4     # speed outside the valid range
uint8 STATUS_OUTSIDE_MAP = 5      # operating point outside the gain map grid

std_msgs/Header header            # stamp: the time the estimate refers to
bool valid                        # true only when every field below may be used
uint8 status                      # one of STATUS_*
float64 crank_angle_rad           # 720-deg cycle crank angle at the stamp [rad], 0..4*pi
float64 engine_speed_rad_s        # mean crank speed over the analysis window [rad/s]
float64 engine_speed_rpm          # the same speed [rev/min]
float64 load                      # engine load used for the gain map [1], NaN if unknown
float64 window_s                  # length of the analysis window [s]
float64[] order                   # engine orders (2.0 = firing order of an inline 4) [1]
float64[] frequency_hz            # frequency of each order at the mean speed [Hz]
float64[] amplitude_n             # chassis-force harmonic amplitude per order [N]
float64[] phase_rad               # chassis-force harmonic phase per order [rad], see above
float64[] speed_amplitude_rad_s   # crank-speed harmonic amplitude per order [rad/s]
float64[] speed_phase_rad         # crank-speed harmonic phase per order [rad], same convention
float64[] quality                 # per order, 0 (useless) .. 1 (clean) [1]

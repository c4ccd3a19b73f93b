# Edges of one engine position sensor (crank tooth wheel or cam) seen during one
# block of time. A block with no edges is still published: it says "nothing was
# seen in [window_start_ns, window_end_ns)", which differs from "no data".
#
# All times are integer nanoseconds on the publisher's ROS clock (sim time when
# use_sim_time is true), the same clock as header.stamp.

uint8 SENSOR_CAS = 0   # crank angle sensor (60-2 tooth wheel on the crankshaft)
uint8 SENSOR_CAM = 1   # cam sensor (one edge per 720 deg of crank, the phase reference)

uint8 EDGE_FALLING = 0
uint8 EDGE_RISING = 1

std_msgs/Header header        # stamp: end of the window (when the block was closed)
uint8 sensor                  # SENSOR_CAS or SENSOR_CAM
uint32 teeth_per_rev          # CAS: wheel pitch count incl. missing teeth (60); CAM: 0
uint32 missing_teeth          # CAS: teeth removed for the reference gap (2); CAM: 0
int64 timer_resolution_ns     # resolution of the sensor timer that stamped the edges [ns]
int64 window_start_ns         # start of the observed window, inclusive [ns]
int64 window_end_ns           # end of the observed window, exclusive [ns]
uint64 sequence               # block counter of this publisher, +1 per message
int64[] edge_time_ns          # edge times, ascending, within the window [ns]
uint8[] edge_polarity         # EDGE_RISING/EDGE_FALLING per edge, or empty when one polarity is used

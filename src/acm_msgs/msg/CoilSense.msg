# What the coil amplifier measures itself, for one block, sampled at a fixed
# rate: terminal voltages and currents of both coils. Sample i applies at
# start_time_ns + i / sample_rate_hz. No lab sensor is involved.

uint8 STATE_ACTIVE = 0            # following commands
uint8 STATE_IDLE = 1              # no command yet, zero current
uint8 STATE_FAILSAFE = 2          # command expired or invalid: ramping to zero current

std_msgs/Header header            # stamp: end of the block
int64 start_time_ns               # time of the first sample [ns]
float64 sample_rate_hz            # sample rate of the arrays [Hz]
uint64 sequence                   # block counter
uint8 state                       # one of STATE_*
float64 supply_voltage_v          # supply (battery) voltage [V]
float64 carrier_frequency_hz      # injected inductance-sensing carrier [Hz], 0 if off
float64[] voltage_1_v             # coil 1 terminal voltage [V]
float64[] voltage_2_v             # coil 2 terminal voltage [V]
float64[] current_1_a             # coil 1 current [A]
float64[] current_2_a             # coil 2 current [A]

# What the engine control unit knows anyway and shares on the vehicle bus.
# Optional inputs to the estimator's gain map. NaN where a value is unknown.

int8 GEAR_PARK = -2
int8 GEAR_REVERSE = -1
int8 GEAR_NEUTRAL = 0
int8 GEAR_DRIVE = 1           # automatic transmission in D (in-gear idle)
int8 GEAR_UNKNOWN = 127       # values 2..9: manual gears, numbered

std_msgs/Header header
float64 load                  # engine load, fraction of full load [1], 0..1
float64 throttle              # throttle opening, fraction [1], 0..1
int8 gear                     # one of GEAR_* (or a manual gear number)
float64 coolant_temperature_k # coolant temperature [K]
float64 engine_speed_rpm      # the ECU's own mean speed [rev/min], NaN if not shared
bool fuel_cut                 # true while injection is cut (overrun, coast-down)

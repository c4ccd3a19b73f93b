# Coil drive waveforms for an upcoming time window, sampled at a fixed rate.
# Sample i of each array applies at start_time_ns + i / sample_rate_hz.
# Two drives: a current window (flux arrays empty) has the amplifier's current loop
# follow current_*_a, holding each sample; a flux window (flux_*_wb as long as the
# current arrays) has it hold the coils' flux linkage, interpolated linearly between
# samples, and current_*_a then carry the currents the plan expects (the amplifier's
# low-frequency reference).
# Windows overlap: a newer command replaces an older one from its start time on;
# the amplifier falls back to zero current when the newest window has run out.

uint8 MODE_OFF = 0
uint8 MODE_SHAPED = 1             # Eqs. 17-18 current shaping
uint8 MODE_NAIVE = 2              # half-wave sinusoidal current
uint8 MODE_BIAS = 3               # bias plus differential current
uint8 MODE_FXLMS = 4              # filtered-x LMS peer controller
uint8 MODE_TEST = 5               # open-loop test waveform
uint8 MODE_FLUX = 6               # flux drive: flux linkage per coil, smooth hand-over

std_msgs/Header header            # stamp: when the command was computed
int64 start_time_ns               # time of the first sample [ns], same clock as the stamp
float64 sample_rate_hz            # sample rate of the arrays [Hz]
uint64 sequence                   # command counter of this publisher
bool enable                       # false: amplifier must drive zero current
uint8 mode                        # one of MODE_*
float64[] current_1_a             # coil 1 current (pulls the runner to +x) [A], >= 0
float64[] current_2_a             # coil 2 current (pulls the runner to -x) [A], >= 0
float64[] voltage_ff_1_v          # optional voltage feed-forward for coil 1 [V], empty if unused
float64[] voltage_ff_2_v          # optional voltage feed-forward for coil 2 [V], empty if unused
float64[] flux_1_wb               # flux window: coil 1 flux linkage [Wb], >= 0; empty otherwise
float64[] flux_2_wb               # flux window: coil 2 flux linkage [Wb], >= 0; empty otherwise
float64 force_amplitude_n         # amplitude of the intended actuator force fundamental [N]
float64 force_phase_rad           # phase of the intended force, crank-angle referenced [rad]
bool saturated                    # true when the request was limited by I_max or the supply

# Parameters of the acm_controller `controller` node: the model-based feed-forward
# ACM controller of Lee & Lee (anti-vibration force through T_yc, Eq. 24; current
# shaping, Eqs. 17-18; limits; watchdog). Load with `--ros-args --params-file`.
# One entry per field of acm_controller.core.controller.ControllerSettings, with
# its default; each comment gives the unit ('-' for flags and names) and meaning.
# Keyed /** (any node name): a node renamed with -r __node:=NAME or started under a
# namespace keeps the file; a parameter the node does not declare stops the node.
/**:
  ros__parameters:
    enable: true  # -, drive the coils; false ramps the force out over ramp_s, then zero current
    # -, drive: flux (the amplifier holds each coil's flux linkage, smooth hand-over; no
    # negative stiffness) or a current drive: shaped (Eqs. 17-18), naive (half-wave sine), bias
    mode: flux
    orders: [2.0]  # 1, engine orders to cancel (2 = firing order of an inline 4)
    window_s: 0.03  # s, command window length; longer than a 10 ms block so windows overlap
    sample_rate_hz: 20000.0  # Hz, sample rate of the command arrays (>= 5000)
    ramp_s: 0.2  # s, force ramp from zero to full and back (enable, disable, recovery)
    watchdog_s: 0.05  # s, output is zero when the newest valid estimate is older than this
    watchdog_ramp_s: 0.02  # s, fade of the watchdog and of an invalid estimate (<= watchdog_s)
    supply_voltage_v: 13.5  # V, coil amplifier supply (12 V with the engine off)
    # -, plan currents the supply can drive and send the voltage feed-forward; in shaped
    # mode also smooth the coil split and pre-distort the fundamental when supply-limited
    precompensation: true
    voltage_margin: 0.1  # 1, current drives: fraction of the supply left to the current loop
    flux_voltage_margin: 0.03  # 1, flux drive: fraction of the supply left to the flux loop
    # s, flux drive: a new window is cross-faded from the previous one over this time (no
    # flux step, i.e. no force step, where the amplifier switches windows)
    flux_blend_s: 0.005
    # m, flux drive: the planned runner, anywhere within the sensed deviation of its plan,
    # stays this far from the end stops
    travel_margin_m: 0.0003
    bias_current_a: 1.5  # A, bias current of bias mode (limited by the next setting)
    bias_stiffness_fraction: 0.25  # 1, bias mode: magnetic / runner stiffness at the bias point
    # 1, largest magnetic negative stiffness along the waveform, as a fraction of the runner
    # stiffness K_c + A_c^2/C_b, with the runner anywhere within the deviation margin of its
    # plan (below); the shaping compensates the planned gap, the margin the rest
    stiffness_fraction: 1.05
    # s, extra group delay to compensate (amplifier current-loop lag), on top of the half
    # command sample of the amplifier's zero-order hold (always compensated: 25 us at
    # 20 kHz); the pipeline latency is handled by the crank prediction
    delay_compensation_s: 0.0
    # -, flux drive: predict the crank angle over the window with the crank's own speed ripple
    # at the estimator's orders (its speed harmonics, /acm/harmonic), not along the mean speed
    # alone (the current drives keep the mean-speed line their stiffness margins were set with)
    crank_ripple: true
    # -, sense the runner from the amplifier's own coil voltages and currents
    # (/acm/coil_sense): learn the runner motion the model misses (static offset, other
    # orders) and hold the stiffness limit with a margin for what is still missed
    runner_sensing: true
    # 1, sim time, flux drive: blocks between a coil-sense block and the first command that
    # uses it; 1 lets mount_sim and the controller compute a block side by side, 0 makes
    # the command wait for the sense block of its own block, as the current drives always
    # do (on a vehicle, on the wall clock, the controller takes each one as it comes)
    sense_lag_blocks: 1
    # what the runner sensing gives the plan: plan (the learned runner motion below and a
    # margin from what the plan missed) or monitor (only its pole-contact alarm: the whole
    # travel as margin while one is held; otherwise the plan without runner sensing)
    sensed_runner_use: plan
    sensed_runner_orders: [0.0, 0.5, 1.0, 1.5, 2.0, 4.0]  # 1, current drives' learned orders (0 = static offset)
    # 1, the flux drive's learned orders: none, the sensing gives the flux plan its margin
    # and pole-contact alarm only (its force does not depend on the runner; at the orders
    # it drives the sensed runner carries the coil law's own error)
    flux_sensed_runner_orders: []
    runner_learning_s: 0.3  # s, time constant of that learning
    deviation_margin: 0.8  # 1, margin = this times the largest missed motion over deviation_hold_s
    deviation_fast_margin: 1.2  # 1, ... or this times the last block's (a transient), if larger
    deviation_hold_s: 1.0  # s, sensed time over which the largest missed motion is held
    # m, missed motion assumed until the runner has been sensed for deviation_hold_s (and
    # always, with runner_sensing false)
    deviation_prior_m: 0.00015
    # m, a driven block no free runner fits is the runner on a pole only when a coil's
    # incremental inductance exceeds L_0 g_0 / contact_gap_m (g_0 / 6): the margin becomes
    # the whole travel; otherwise the block counts as unsensed (0: every strong one alarms)
    contact_gap_m: 0.00025
    # 1, flux drive: fitted blocks after each restart of the coils' flux integration that
    # count as unsensed, not as missed runner motion (a fresh fit starts from the centred
    # runner; the contact test still applies; the current drives take every block)
    sensing_settle_fits: 5
    # -, plan with what the coils sense (bounded to +-50 % of nominal): resistance (from
    # the coils' mean voltage and current, with the runner sensing on or off), both (also
    # the runner sensing's fitted coil constant L_0 g_0, once converged; under flux drive
    # it wanders by 10-15 %) or datasheet (neither)
    sensed_coil_planning: resistance
    force_rise_n_per_s: 250.0  # N/s, fastest rise of the commanded force amplitude (tip-in)
    mount_params_file: ''  # -, mount parameter YAML (Table 2 layout); '' = shipped Table 2
    actuator_params_file: ''  # -, actuator parameter YAML (Table 3 layout); '' = shipped Table 3
    calibration_file: ''  # -, the mount's EOL calibration record (acm-eol YAML); '' = none, the nominal model
    mount_temperature_source: ''  # -, where mount_temperature_c comes from ('ECU coolant', 'ECU ambient'); '' = no temperature input
    mount_temperature_c: 23.0  # degC, mount temperature input (used when mount_temperature_source is set)

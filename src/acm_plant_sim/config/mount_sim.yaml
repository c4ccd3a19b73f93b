# Parameters of the acm_plant_sim `mount_sim` node: the hydraulic mount of acm_model
# (Tables 2 and 3) with the two-coil Maxwell actuator (Eq. 13, end stops), the PI coil
# amplifier on the supply, the inductance-sensing carrier and the fail-safe.
#
# Written by `python -m acm_tools.param_files` from the settings classes
# (each line: default  # [unit] meaning (allowed values)). Use with
#   mount_sim --ros-args --params-file THIS_FILE
# Keyed /** (any node name): a node renamed with -r __node:=NAME or started under a
# namespace keeps the file; a parameter the node does not declare stops the node.
/**:
  ros__parameters:

    # -- mount plant: integration, amplifier, carrier, chassis (acm_plant_sim.core.mount_settings.MountSettings) --
    integration_rate_hz: 200000.0             # [Hz] integration and amplifier loop rate; a block must be whole steps (10 steps per 20 kHz command sample: the amplifier within 1 us of continuous time; at 20 kHz its 100 Hz force came out 2.6 % short and 0.8 deg early) (>= 5000 and <= 1e+06)
    supply_voltage_v: 13.5                    # [V] coil amplifier supply voltage (>= 1 and <= 60)
    current_loop_bandwidth_hz: 1500.0         # [Hz] bandwidth of the amplifier PI current loop (at the nominal inductance) (>= 50 and <= 5000)
    current_loop_integral_hz: 150.0           # [Hz] corner of the integral part of the current loop (0: proportional only) (>= 0 and <= 2000)
    use_voltage_feedforward: true             # add the command's voltage feed-forward to the current loop
    flux_loop_bandwidth_hz: 1500.0            # [Hz] bandwidth of the amplifier flux loop (flux command windows) (>= 50 and <= 10000)
    flux_correction_hz: 2.0                   # [Hz] natural frequency of the flux estimate's correction by the current model at the planned gap, which also adapts the resistance estimate (below it the drive follows the planned currents) (>= 0.01 and <= 20)
    coil_resistance_drift: 0.0                # [1] true coil resistance change over resistance_drift_time_s, fraction of R (copper warming; the amplifier is not told) (>= -0.5 and <= 1)
    resistance_drift_time_s: 60.0             # [s] time over which the coil resistance drifts, linearly from the first block (>= 0.1 and <= 100000)
    current_sense_offset_a: 0.0               # [A] offset of the amplifier's current measurement (coil_sense and its loops) (>= -0.2 and <= 0.2)
    current_sense_auto_zero: true             # a drawn unit's amplifier firmware zeroes its current sensing while idle (no command or a disabled one, reference at zero, bridge at 0 V): after 20 ms for the current to decay it averages each coil's reading over 30 ms and subtracts the mean from every later reading (the offset to within half an ADC LSB); the ideal plant has no firmware offset to zero
    dead_time_compensation: true              # a drawn unit's amplifier firmware adds the datasheet dead-time error 2 t_d f_pwm (V_s + V_d) (with the sign of the measured current, linear within the PWM ripple) and the two switches' 2 R_sw i to its duty (nominal values, hardware.AMPLIFIER_DATASHEET, never the unit's); the ideal plant has no bridge
    command_rate_hz: 20000.0                  # [Hz] sample rate the amplifier accepts for coil commands (others are rejected) (>= 1000 and <= 200000)
    command_horizon_s: 0.1                    # [s] longest coil command window accepted (longer ones are refused): no command holds the coils beyond this, the fail-safe takes over when the newest window runs out (>= 0.005 and <= 1)
    failsafe_ramp_s: 0.01                     # [s] ramp time of the current reference from I_max to zero without a command (>= 0.001 and <= 0.02)
    carrier_frequency_hz: 0.0                 # [Hz] inductance-sensing carrier added to both current references (0: off) (>= 0 and <= 10000)
    carrier_amplitude_a: 0.05                 # [A] amplitude of the sensing carrier current (>= 0 and <= 0.5)
    chassis: 'fixed'                          # chassis side: fixed base (exciter test) or a mass-spring-damper (one of fixed, mass_spring)
    chassis_mass_kg: 40.0                     # [kg] effective chassis mass at the mount (>= 0.1 and <= 10000)
    chassis_frequency_hz: 35.0                # [Hz] natural frequency of the chassis mode (>= 1 and <= 500)
    chassis_damping_ratio: 0.05               # [1] damping ratio of the chassis mode (>= 0 and <= 1)
    output_rate_hz: 20000.0                   # [Hz] sample rate of /lab/* and /acm/coil_sense (divides the integration rate) (>= 1000 and <= 200000)

    # -- node: mount and actuator files (Tables 2 and 3), commanders, hardware unit (acm_plant_sim.mount_node.NodeSettings) --
    mount_params_file: ''                     # mount parameter YAML (Table 2 layout); empty: Table 2
    actuator_params_file: ''                  # actuator parameter YAML (Table 3 layout); empty: Table 3
    command_publishers: ['controller', 'fxlms_controller']  # the only nodes whose /acm/coil_command the amplifier obeys: while any other node publishes the topic, every command is refused and the coils go to zero (ERROR in /diagnostics); ['*']: any node. On a vehicle, SROS2 enclaves keep others off the domain (docs/setup.md)
    unit_seed: -1                             # the simulated hardware: -1 the ideal model (the datasheet unit); N >= 0 unit N of the population of acm_plant_sim.core.hardware, drawn from its tolerances (docs/hardware.md), the parameter files its nominal values (>= -1 and <= 1e+09)
    ambient_temperature_c: 23.0               # [degC] the drawn unit's ambient temperature (its rubber, fluid and copper); not used with unit_seed -1 (>= -40 and <= 125)
    hardware_effects: ['pole_area', 'iron_gap', 'leakage', 'eddy', 'saturation', 'hysteresis', 'coil_resistance', 'pwm', 'supply', 'sense_offset', 'sense_gain', 'sense_quantisation', 'thermal', 'rubber_spread', 'temperature']  # the drawn unit's effects left on, the others ideal (names of acm_plant_sim.core.hardware.EFFECTS); not used with unit_seed -1

    # -- sim-time block protocol participant (acm_graph.sim_sync.ParticipantSettings) --
    sync_blocks: true                         # take part in the sim-time block protocol (false: wall time)
    block_timeout_s: 2.0                      # [s] wall-clock wait for a block's inputs before going on without them (>= 0.01 and <= 60)
    drop_after_misses: 3                      # [1] consecutive misses after which a silent upstream node is not waited for (>= 1 and <= 1000)
    diagnostics_period_blocks: 10             # [1] publish /diagnostics every this many blocks (>= 1 and <= 10000)

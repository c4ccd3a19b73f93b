# Parameters of engine_sim: the simulated 2.0 l in-line 4 engine, its CAS/CAM
# sensors and the engine-side motion of the roll-front mount.
#
# One ROS parameter per field of acm_plant_sim.core.engine.EngineSettings, same
# names, flat. Comments give [unit], meaning and allowed range; the settings
# class holds the same text and checks it (a bad value is refused with one line
# naming the parameter). Time is in s here, integer ns inside the simulator.
#
# Angle convention: cycle crank angle theta in [0, 720) deg, 0 at cylinder-1
# TDC of firing; tooth j (0..57, 0 = first after the gap) at revolution angle
# tooth0_angle_deg + 6 j; cam edge at cycle angle cam_edge_angle_deg.
#
# Defaults give, at 750 rev/min idle in D: firing-order (25 Hz) speed ripple
# about 2.3 rad/s (+-22 rev/min) and mount displacement about 0.1 mm; about
# 0.9 rad/s at 1500 and 3000 rev/min (load 0.3). Roll mode 10 Hz, zeta 0.1.
# Keyed /** (any node name): a node renamed with -r __node:=NAME or started under a
# namespace keeps the file; a parameter the node does not declare stops the node.
/**:
  ros__parameters:

    # -- scenario: what the engine is asked to do (acm_plant_sim/core/scenario.py) --
    scenario: 'idle_d'                      # idle_d (750 rev/min idle in D, the paper's test), steady, runup (speed sweep), tip_in (load step), coast_down (fuel cut, motored)
    seed: 1                                 # [1] seed of every random stream (tooth errors, cylinders, combustion, jitter) (0 .. 2147483647)
    idle_speed_rpm: 750.0                   # [rev/min] idle_d: mean idle speed (>= 500 and <= 1500)
    idle_load: 0.2                          # [1] idle_d: load in D (cylinder charge, 0 closed throttle .. 1 wide open) (>= 0 and <= 1)
    steady_speed_rpm: 1500.0                # [rev/min] steady and tip_in: mean speed held (>= 600 and <= 3000)
    steady_load: 0.3                        # [1] steady: load (>= 0 and <= 1)
    runup_start_rpm: 800.0                  # [rev/min] runup: speed at t = 0 (>= 500 and <= 6500)
    runup_end_rpm: 3000.0                   # [rev/min] runup: speed reached at runup_duration_s, then held (>= 500 and <= 6500)
    runup_duration_s: 10.0                  # [s] runup: duration of the linear sweep (>= 0.1 and <= 3600)
    runup_load: 0.4                         # [1] runup: load during the sweep (>= 0 and <= 1)
    tip_in_load_before: 0.15                # [1] tip_in: load before the step (>= 0 and <= 1)
    tip_in_load_after: 0.8                  # [1] tip_in: load after the step (>= 0 and <= 1)
    tip_in_time_s: 1.0                      # [s] tip_in: time of the load step (>= 0 and <= 3600)
    coast_down_start_rpm: 4000.0            # [rev/min] coast_down: speed at t = 0 (fuel cut, closed throttle throughout) (>= 1000 and <= 6500)
    coast_down_end_rpm: 1200.0              # [rev/min] coast_down: speed reached at coast_down_duration_s, then held (motored) (>= 500 and <= 6500)
    coast_down_duration_s: 10.0             # [s] coast_down: duration of the fall (>= 0.1 and <= 3600)
    gear: 1                                 # [1] gear reported by steady, runup, tip_in, coast_down (-2 P, -1 R, 0 N, 1 D, 2..9 manual); idle_d is always D (>= -2 and <= 9)
    coolant_temperature_k: 363.15           # [K] coolant temperature reported (>= 230 and <= 400)

    # -- geometry and masses: 2.0 l in-line 4, 4-stroke, firing order 1-3-4-2 --
    bore_m: 0.086                           # [m] cylinder bore (>= 0.04 and <= 0.15)
    stroke_m: 0.086                         # [m] piston stroke (4 x 0.5 l = 2.0 l) (>= 0.04 and <= 0.15)
    conrod_length_m: 0.1435                 # [m] con-rod length, centre to centre (>= 0.05 and <= 0.4)
    compression_ratio: 10.5                 # [1] geometric compression ratio (>= 6 and <= 20)
    reciprocating_mass_kg: 0.6              # [kg] reciprocating mass per cylinder: piston, rings, pin, small-end share of rod (>= 0 and <= 3)
    crank_inertia_kg_m2: 0.2                # [kg m^2] J0: crank, flexplate, torque-converter impeller, rotating share of rods (>= 0.02 and <= 2)

    # -- gas exchange (angles from the cylinder's firing TDC) --
    manifold_pressure_closed_pa: 20000.0    # [Pa] intake manifold pressure at load 0 (closed throttle, overrun) (>= 5000 and <= 100000)
    manifold_pressure_wot_pa: 98000.0       # [Pa] intake manifold pressure at load 1 (wide open throttle) (>= 30000 and <= 300000)
    manifold_time_constant_s: 0.1           # [s] lag of the cylinder charge behind the commanded load (manifold filling) (>= 0.001 and <= 2)
    exhaust_pressure_pa: 105000.0           # [Pa] pressure during the exhaust stroke (>= 80000 and <= 300000)
    crankcase_pressure_pa: 100000.0         # [Pa] crankcase pressure under the pistons (>= 50000 and <= 150000)
    intake_valve_close_deg: -140.0          # [deg] intake valve closing, crank angle from firing TDC (-140: 40 deg ABDC) (>= -175 and <= -90)
    exhaust_valve_open_deg: 130.0           # [deg] exhaust valve opening, crank angle from firing TDC (130: 50 deg BBDC) (>= 90 and <= 180)
    blowdown_duration_deg: 60.0             # [deg] crank angle over which the cylinder blows down to the exhaust pressure (>= 1 and <= 120)

    # -- combustion: single zone, Wiebe heat release, linear in load --
    polytropic_exponent: 1.3                # [1] polytropic exponent of compression and expansion (wall heat loss included) (>= 1.05 and <= 1.4)
    volumetric_efficiency: 0.95             # [1] trapped air relative to p_im V_d / (R T_im) (>= 0.3 and <= 1.3)
    intake_temperature_k: 320.0             # [K] charge temperature at intake (>= 230 and <= 400)
    fuel_energy_per_air_mass_j_per_kg: 2990000.0  # [J/kg] fuel energy per kg of trapped air: LHV / AFR (gasoline 44e6 / 14.7) (>= 0 and <= 4e+06)
    heat_release_fraction_low_load: 0.62    # [1] apparent heat release / fuel energy at load 0 (wall heat loss, retard) (>= 0 and <= 1)
    heat_release_fraction_full_load: 0.88   # [1] apparent heat release / fuel energy at load 1 (>= 0 and <= 1)
    combustion_start_low_load_deg: -10.0    # [deg] start of combustion at load 0, crank angle from firing TDC (retarded idle) (>= -60 and <= 30)
    combustion_start_full_load_deg: -18.0   # [deg] start of combustion at load 1, crank angle from firing TDC (>= -60 and <= 30)
    burn_duration_low_load_deg: 60.0        # [deg] Wiebe burn duration at load 0 (>= 10 and <= 120)
    burn_duration_full_load_deg: 48.0       # [deg] Wiebe burn duration at load 1 (>= 10 and <= 120)
    wiebe_efficiency: 5.0                   # [1] Wiebe parameter a (burnt fraction 1 - exp(-a) at the end of the duration) (>= 1 and <= 10)
    wiebe_exponent: 2.0                     # [1] Wiebe form factor m (>= 0.5 and <= 5)
    combustion_cov: 0.015                   # [1] cycle-to-cycle coefficient of variation of the combustion pressure rise (>= 0 and <= 0.3)
    combustion_phase_std_deg: 1.0           # [deg] cycle-to-cycle standard deviation of the combustion phasing (>= 0 and <= 10)
    cylinder_variation: 0.03                # [1] fixed cylinder-to-cylinder combustion factors, uniform in 1 +- this (>= 0 and <= 0.3)

    # -- friction and the slow governor that holds the scenario's mean speed --
    friction_torque_nm: 13.0                # [N m] friction torque a_f of T_fric = a_f + b_f w (FMEP-like, accessories incl.) (>= 0 and <= 200)
    friction_viscous_nm_s_per_rad: 0.04     # [N m s/rad] friction slope b_f (>= 0 and <= 1)
    governor_bandwidth_hz: 0.5              # [Hz] natural frequency of the mean-speed governor (keep well below firing) (>= 0.02 and <= 2)
    governor_filter_hz: 4.0                 # [Hz] corner of the two low-passes on the speed the governor sees (>= 0.2 and <= 20)

    # -- engine roll about the torque-roll axis and the roll-front mount --
    roll_inertia_kg_m2: 12.0                # [kg m^2] powertrain inertia about the torque-roll axis (>= 0.5 and <= 200)
    roll_frequency_hz: 10.0                 # [Hz] roll natural frequency on the mounts (>= 2 and <= 40)
    roll_damping_ratio: 0.1                 # [1] damping ratio of the roll mode (>= 0 and <= 1)
    mount_lever_arm_m: 0.35                 # [m] distance of the roll-front mount from the roll axis (x = -lever phi) (>= 0.01 and <= 2)
    sensor_on_block: true                   # CAS and CAM fixed to the rolling block: they see theta - phi

    # -- crank wheel (CAS), cam edge (CAM) and sensor timer --
    wheel_teeth: 60                         # [1] tooth pitches per revolution incl. the gap (>= 12 and <= 180)
    wheel_missing_teeth: 2                  # [1] teeth removed for the reference gap (>= 1 and <= 4)
    tooth0_angle_deg: 270.0                 # [deg] crank revolution angle of the first tooth edge after the gap (>= 0 and <= 360)
    cam_edge_angle_deg: 630.0               # [deg] cycle angle of the cam edge (630: 90 deg before cylinder-1 firing TDC) (>= 0 and <= 720)
    tooth_pitch_error_std_deg: 0.05         # [deg] standard deviation of the fixed per-tooth edge angle error (>= 0 and <= 0.5)
    wheel_runout_deg: 0.0                   # [deg] once-per-revolution edge angle error of an eccentric wheel (amplitude; phase drawn with the tooth errors), added to them (>= 0 and <= 0.5)
    timer_resolution_ns: 1000               # [ns] sensor timer resolution: edge stamps are floored to multiples of it (>= 1 and <= 100000)
    edge_jitter_std_ns: 500.0               # [ns] standard deviation of the Gaussian edge timing jitter (>= 0 and <= 100000)

    # -- sensor fault, injected once (on true edge times) --
    fault_kind: 'none'                      # none, missed_tooth (one CAS edge lost), extra_edge (one spurious CAS edge), dropout (no CAS/CAM edges for dropout_duration_s)
    fault_time_s: 1.0                       # [s] time of the sensor fault (>= 0 and <= 1e+06)
    dropout_duration_s: 0.05                # [s] dropout: time without any CAS or CAM edge (>= 0 and <= 1000)

    # -- outputs and integration --
    displacement_rate_hz: 10000.0           # [Hz] sample rate of the mount displacement and of the truth signals (>= 100 and <= 1e+06)
    integration_step_ns: 50000              # [ns] fixed RK4 step; must divide the displacement sample period (>= 1000 and <= 200000)

    # -- time source: blocks, participants, pacing (acm_plant_sim.engine_node.TimeSourceSettings) --
    block_s: 0.01                             # [s] block length: the time advanced per step of the graph (>= 0.001 and <= 0.1)
    duration_s: 0.0                           # [s] simulated time to run, then stop (0: run until interrupted) (>= 0 and <= 1e+06)
    real_time: false                          # pace blocks to the wall clock instead of sim time
    rate_factor: 1.0                          # [1] in real_time mode, sim seconds per wall second (>= 0.01 and <= 100)
    participants: ['auto']                    # node names the sim-time source waits for each block; ['auto']: every node of the block protocol found within 5 s of the start (and on while more appear); ['']: nobody
    block_timeout_s: 2.0                      # [s] wall-clock wait for the participants of a block before going on (>= 0.01 and <= 60)
    startup_timeout_s: 30.0                   # [s] wall-clock wait for every participant to appear before the first block (>= 0 and <= 600)
    settle_s: 0.5                             # [s] extra wall-clock wait after all participants appeared (DDS matching) (>= 0 and <= 10)
    lead_blocks: 1                            # [1] blocks the time source runs ahead of its slowest participant: 1 lets the engine and the estimator compute the next block while the mount and the controller finish this one (their inputs still gate each block: the same results); 0 waits for every block before the next (>= 0 and <= 1)
    drop_after_misses: 3                      # [1] consecutive misses after which a participant is no longer waited for (>= 1 and <= 1000)
    exit_when_done: true                      # exit (code 0) when duration_s has been simulated
    diagnostics_period_blocks: 10             # [1] publish /diagnostics every this many blocks (>= 1 and <= 10000)

    # -- the mounts it shakes (acm_plant_sim.engine_node.MountOutputSettings) --
    mount_namespaces: ['']                    # namespace of each mount's ACM ('' the root: lab/engine_displacement; '/front': /front/lab/engine_displacement)
    mount_displacement_ratios: [1.0]          # [1] each mount's displacement over the roll-front mount's, one per namespace (signed lever-arm ratio; nonzero, within -10 .. 10)

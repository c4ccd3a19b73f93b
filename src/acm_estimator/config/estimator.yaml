# Parameters of the acm_estimator `estimator` node: 60-2 crank decoding with the cam
# phase, tooth-pitch error learning in fuel cut, firing-order harmonics of the crank
# speed, and the gain map to the chassis-force harmonic (paper Section 5).
#
# Written by `python -m acm_tools.param_files` from the settings classes
# (each line: default  # [unit] meaning (allowed values)). Use with
#   estimator --ros-args --params-file THIS_FILE
# Keyed /** (any node name): a node renamed with -r __node:=NAME or started under a
# namespace keeps the file; a parameter the node does not declare stops the node.
/**:
  ros__parameters:

    # -- estimator core: decoding, tooth learning, harmonics, gain map (acm_estimator.core.settings.EstimatorSettings) --
    teeth_per_rev: 60                         # [1] tooth pitches per crank revolution, missing teeth included (>= 12 and <= 360)
    missing_teeth: 2                          # [1] teeth removed to mark the reference gap (>= 1 and <= 3)
    tooth0_angle_deg: 270.0                   # [deg] crank revolution angle of the edge of the first tooth after the gap (0 = cylinder-1 TDC) (>= 0 and <= 360)
    cam_edge_angle_deg: 630.0                 # [deg] cycle crank angle of the cam edge (one per 720 deg) (>= 0 and <= 720)
    cam_tolerance_deg: 45.0                   # [deg] largest deviation of a cam edge from its expected crank angle that still counts as the cam edge (>= 1 and <= 170)
    timer_resolution_ns: 1000                 # [ns] sensor timer tick; edge times are assumed floored to it, the decoder adds half a tick and widens the tooth-period test by two ticks (>= 0 and <= 1e+06)
    pitch_tolerance: 0.2                      # [1] relative deviation of a tooth period from the same pitch one revolution before (scaled by the speed trend) that is accepted, beyond two timer ticks (0.2: 0.83 to 1.2 times the expected period) (>= 0.02 and <= 0.3)
    gap_ratio_min: 2.4                        # [1] smallest gap-period / neighbour-period ratio of a gap candidate while searching (>= 1.5)
    gap_ratio_max: 3.7                        # [1] largest gap-period / neighbour-period ratio of a gap candidate while searching (>= 1.5)
    dropout_periods: 4.0                      # [1] silence longer than this many expected tooth periods is a dropout (signal lost) (>= 1.5 and <= 100)
    min_rpm: 300.0                            # [rev/min] lowest plausible engine speed; below it the state is OUT_OF_RANGE (>= 10)
    max_rpm: 7000.0                           # [rev/min] highest plausible engine speed; above it the state is OUT_OF_RANGE (>= 100 and <= 30000)
    max_extrapolation_s: 0.05                 # [s] how far past the last confirmed tooth edge the crank state is extrapolated with the current mean speed (>= 0 and <= 1)
    history_s: 0.5                            # [s] how long decoded tooth points are kept for crank-state look-ups (>= 0.05 and <= 10)
    stroke_m: 0.086                           # [m] piston stroke (crank radius = stroke / 2) (> 0)
    conrod_m: 0.1435                          # [m] connecting-rod length, big end to small end (> 0)
    reciprocating_mass_kg: 0.6                # [kg] reciprocating mass per cylinder (piston, pin, small end) (>= 0)
    crank_inertia_kg_m2: 0.2                  # [kg m^2] rotating inertia J0 of crank, flywheel and what turns with them (> 0)
    learn_tooth_errors: true                  # learn the tooth-pitch errors while the ECU reports fuel cut
    apply_learned_table: true                 # apply a newly learned table when a fuel cut ends
    learn_rpm_min: 1500.0                     # [rev/min] lowest speed of revolutions used for learning (>= 300)
    learn_rpm_max: 4000.0                     # [rev/min] highest speed of revolutions used for learning (>= 300)
    learn_min_revolutions: 100                # [1] revolutions needed before a learned table is given (>= 10)
    learn_min_speed_ratio: 1.6                # [1] highest / lowest learning speed needed to separate the compression ripple (1/w^2) from the tooth errors (>= 1)
    learn_settle_revolutions: 2               # [1] revolutions ignored after the fuel cut starts (last combustion events) (>= 0 and <= 100)
    orders: [2.0]                             # [1] engine orders reported (2 = firing order of an inline 4; 4 and 6 optional)
    nuisance_orders: [4.0, 6.0, 8.0]          # [1] further orders fitted (not reported unless in orders) so that they do not leak into the reported ones
    window_deg: 360.0                         # [deg] analysis window, whole firing periods (180, 360, 540 or 720); a new window ends every 180 deg (>= 180 and <= 720)
    average_windows: 1                        # [1] number of consecutive windows whose phasors are averaged (>= 1 and <= 1000)
    trend_degree: 3                           # [1] degree of the polynomial mean-speed trend removed in each window (run-up, coast-down) (>= 1 and <= 5)
    quality_phase_ref_deg: 5.0                # [deg] phase standard error at which the quality is 0.5 (> 0.01)
    map_rpm_margin: 100.0                     # [rev/min] speeds this far outside the map grid are clamped to its edge; beyond it the estimate is OUTSIDE_MAP (>= 0)
    map_load_margin: 0.05                     # [1] loads this far outside the map grid are clamped to its edge; beyond it the estimate is OUTSIDE_MAP (>= 0)

    # -- node: files and publishing (acm_estimator.node.NodeSettings) --
    gain_map_file: 'default'                  # gain map YAML; 'default': the shipped map; '': none (force fields NaN)
    gain_map_scale: 1.0                       # [1] signed factor on the gain map: this mount moves that many times the map's mount (lever-arm ratio on the roll axis; -0.857: a rear mount 0.30 m behind it); not 0 (>= -10 and <= 10)
    tooth_table_file: ''                      # tooth-pitch error table to load at start ("" for none)
    learned_table_out: ''                     # file to write each tooth table learned in a fuel cut ("": no)
    publish: 'every_block'                    # every_block: one estimate per block, the newest window re-referenced to the block end (fresh crank angle); every_window: one per analysis window (180 deg) (one of every_block, every_window)
    max_age_s: 0.1                            # [s] every_block: newest window older than this gives an invalid estimate (>= 0 and <= 10)

    # -- sim-time block protocol participant (acm_graph.sim_sync.ParticipantSettings) --
    sync_blocks: true                         # take part in the sim-time block protocol (false: wall time)
    block_timeout_s: 2.0                      # [s] wall-clock wait for a block's inputs before going on without them (>= 0.01 and <= 60)
    drop_after_misses: 3                      # [1] consecutive misses after which a silent upstream node is not waited for (>= 1 and <= 1000)
    diagnostics_period_blocks: 10             # [1] publish /diagnostics every this many blocks (>= 1 and <= 10000)

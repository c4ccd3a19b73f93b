# Parameters of the acm_plant_sim `exciter_sim` node: the exciter rig of the paper's
# Fig. 17 (a stepped sine of the engine-side displacement, the rig's reference on
# acm/harmonic in place of the estimator) and the graph's time source.
#
# Written by `python -m acm_tools.param_files` from the settings classes
# (each line: default  # [unit] meaning (allowed values)). Use with
#   exciter_sim --ros-args --params-file THIS_FILE
# Keyed /** (any node name): a node renamed with -r __node:=NAME or started under a
# namespace keeps the file; a parameter the node does not declare stops the node.
/**:
  ros__parameters:

    # -- exciter rig: the stepped sine of the dynamic-stiffness test (acm_plant_sim.core.exciter.ExciterSettings) --
    frequencies_hz: [20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]  # [Hz] frequencies of the stepped sine, in the order run (each 1 .. 1000)
    amplitude_m: 0.0001                       # [m] engine-side displacement amplitude X (the paper: 0.1 mm) (> 0 and <= 0.002)
    dwell_s: 1.5                              # [s] time at each frequency, its fades included (>= 0.2 and <= 600)
    fade_s: 0.2                               # [s] raised-cosine fade in and out at each step (less than half dwell_s) (>= 0 and <= 10)
    sweeps: 2                                 # [1] 1: the frequencies once; 2: twice, the ACM off in the first sweep and on in the second (enable the controller at the sweep length) (>= 1 and <= 2)

    # -- time source: blocks, participants, pacing (acm_plant_sim.time_source_node.TimeSourceSettings) --
    block_s: 0.01                             # [s] block length: the time advanced per step of the graph (>= 0.001 and <= 0.1)
    duration_s: 0.0                           # [s] simulated time to run, then stop (0: run until interrupted; exciter_sim: its program, cut here if this is shorter) (>= 0 and <= 1e+06)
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

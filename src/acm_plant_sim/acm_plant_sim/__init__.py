"""The simulated vehicle and ACM: ``engine_sim`` (engine, CAM/CAS pulses, engine-side
mount motion, the sim-time source) and ``mount_sim`` (hydraulic mount, two-coil
actuator, coil amplifier, lab sensors). The physics is in :mod:`acm_plant_sim.core`
and :mod:`acm_model`; ``engine_node`` and ``mount_node`` are the ROS shells.
"""

"""Pure cores of acm_plant_sim (no ROS): numbers in, numbers out.

Modules
-------
engine
    Crankshaft dynamics, gas and inertia torques, engine roll and the
    roll-front mount displacement (``EngineSimulator``; model in
    ``docs/engine_model.md``).
engine_settings
    ``EngineSettings``: every parameter of the engine simulator.
cylinder
    The cylinder pressure tables (gas exchange, compression, combustion).
engine_kernels
    The engine's numba kernels: RK4 steps of crank and roll, gas torque.
crank_sensors
    The 60-2 crank wheel (CAS) and cam (CAM) edges with tooth errors,
    jitter, timer quantisation and faults; the angle convention.
scenario
    Target mean speed, load, gear and fuel cut versus time.
mount_plant
    The simulated ACM mount, actuator and coil amplifier.
command_schedule
    The amplifier's command memory: coil command windows, newest wins.
kernels, build_kernels
    How the numba kernels are compiled (ahead of time, or JIT).
"""

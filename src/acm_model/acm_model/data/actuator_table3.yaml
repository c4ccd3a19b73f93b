# Two-coil Maxwell-force actuator of Lee & Lee, Table 3, in SI units, plus the
# runner travel limits the simulator needs. Loaded by
# acm_model.params.load_actuator_params(); every key is required.
actuator:
  permeability_h_per_m: 1.2566370614359173e-6  # mu_0 = 4 pi 1e-7, absolute permeability [H/m] (= Wb/(A m))
  coil_turns: 400                          # N, turns per coil [1]
  max_current_a: 4.0                       # I_max, maximum coil current [A]
  pole_area_m2: 2.68e-4                    # A_p, pole face area, 268 mm^2 [m^2]
  nominal_gap_m: 1.5e-3                    # g_0, nominal air gap of each coil [m]
  # L, Table 3's measured coil inductance [H], kept for reference only. The
  # coil model is the ideal air-gap magnet of Eq. 13: flux linkage
  # lambda = Lambda i / g with Lambda = mu_0 N^2 A_p / 2 (17.96 mH at g_0),
  # the only inductance whose co-energy gives Eq. 13's force and the one
  # Eq. 26 uses. The smaller measured figure is read as the small-signal
  # inductance at the measuring frequency (eddy currents in solid iron); see
  # docs/coil_model.md.
  measured_inductance_h: 10.0e-3
  coil_resistance_ohm: 4.0                 # R, coil resistance [ohm]
  # Runner end stops: the pole faces stop the runner before the gap closes,
  # at this smallest remaining air gap [m] (a non-magnetic shim).
  min_gap_m: 0.1e-3

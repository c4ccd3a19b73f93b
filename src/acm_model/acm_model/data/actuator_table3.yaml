# Two-coil Maxwell-force actuator of Lee & Lee, Table 3, in SI units, plus the
# runner travel limits the simulator needs. Loaded by
# acm_model.params.load_actuator_params(); every key is required.
actuator:
  permeability_h_per_m: 1.2566370614359173e-6  # mu_0 = 4 pi 1e-7, absolute permeability [H/m] (= Wb/(A m))
  coil_turns: 400                          # N, turns per coil [1]
  max_current_a: 4.0                       # I_max, maximum coil current [A]
  pole_area_m2: 2.68e-4                    # A_p, pole face area, 268 mm^2 [m^2]
  nominal_gap_m: 1.5e-3                    # g_0, nominal air gap of each coil [m]
  # L, coil inductance at the nominal gap as measured [H]. The ideal-gap
  # circuit behind Eq. 13 gives mu_0 N^2 A_p / (2 g_0) = 18 mH; the measured
  # 10 mH is what the amplifier sees (iron path, eddy currents). The coil
  # model keeps the measured value and the 1/gap law: L(g) = L g_0 / g.
  coil_inductance_h: 10.0e-3
  coil_resistance_ohm: 4.0                 # R, coil resistance [ohm]
  # Runner end stops: the pole faces stop the runner before the gap closes,
  # at this smallest remaining air gap [m] (a non-magnetic shim).
  min_gap_m: 0.1e-3

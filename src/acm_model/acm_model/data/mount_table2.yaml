# Hydraulic active engine mount (ACM) of Lee & Lee, Table 2, in SI units.
# Symbols follow the paper's Fig. 5 and Eqs. 1-6. Loaded by
# acm_model.params.load_mount_params(); every key is required.
mount:
  main_stiffness_n_per_m: 1.6e5            # K_r, main rubber stiffness [N/m]
  # C_b, volumetric compliance of the rubber walls [m^5/N] (= m^3/Pa). Table 2
  # prints the unit as m^3/N, a misprint: C_b = dV_b / P (Eq. 3) is a volume per
  # pressure, and A_c^2 / C_b in Eq. 14 must be a stiffness [N/m].
  volumetric_compliance_m5_per_n: 5.0e-11
  actuator_stiffness_n_per_m: 1.14e5       # K_c, actuator mechanical spring [N/m]
  bulge_stiffness_n_per_m: 1.0             # K_t, bulge stiffness of the diaphragm (lower chamber), per track displacement [N/m]
  piston_area_m2: 3.337e-3                 # A_e, equivalent piston area of the rubber, 3337 mm^2 [m^2]
  decoupler_area_m2: 1.256e-3              # A_c, decoupler (actuator runner) area, 1256 mm^2 [m^2]
  track_area_m2: 2.0e-5                    # A_t, inertia-track cross section, 20 mm^2 [m^2]
  track_fluid_mass_kg: 5.1e-3              # m_t, fluid mass of the inertia track, 5.1 g [kg]
  runner_mass_kg: 78.5e-3                  # m_c, actuator runner mass, 78.5 g [kg]
  track_damping_n_s_per_m: 0.18            # R_t, inertia-track damping [N s/m]
  actuator_damping_n_s_per_m: 100.0        # R_c, actuator (runner) damping [N s/m]
  fluid_density_kg_per_m3: 1050.0          # rho, fluid density [kg/m^3] (not used by the lumped model)
  height_m: 0.135                          # height of the ACM, 135 mm [m] (geometry only)
  diameter_m: 0.100                        # diameter of the ACM, 100 mm [m] (geometry only)

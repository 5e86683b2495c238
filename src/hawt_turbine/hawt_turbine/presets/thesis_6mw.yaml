# The thesis's 6 MW turbine: Donders (2002), section 3.4 (ECN design values). Today's defaults
# of the scenario's `turbine` section, value for value (hawt_turbine.parameters.TurbineParameters).
# Each value: {value, source}. The design point is the thesis's own (typed in section 3.4); the
# rotor table thesis_6mw is built to reproduce it (tables/PROVENANCE.md), so `design` is null.
name: thesis_6mw
description: the thesis's 6 MW turbine (Donders 2002, section 3.4, ECN values)
aero_table: thesis_6mw
design: null
parameters:
  m_t: {value: 4.9e5, source: "section 3.4 (printed 4.9e8 kg: erratum, see parameters.py)"}
  L_t: {value: 95.0, source: "section 3.4"}
  R_b: {value: 64.5, source: "section 3.4"}
  c_t: {value: 2.0e6, source: "section 3.4"}
  k_t: {value: 1.0e3, source: "section 3.4"}
  c_d: {value: 3.3e8, source: "section 3.4"}
  k_d: {value: 3.1e6, source: "section 3.4"}
  J_r: {value: 2.6e7, source: "section 3.4"}
  J_g: {value: 2.9e6, source: "section 3.4 (slow-shaft equivalent)"}
  rho: {value: 1.125, source: "section 3.4"}
  P_nom: {value: 6.0e6, source: "section 3.4"}
  Omega_r: {value: 1.162, source: "section 3.4"}
  Omega_g: {value: 1.162, source: "section 3.4 (slow shaft)"}
  V_w: {value: 14.53, source: "section 3.4, design point"}
  theta_p: {value: 0.136, source: "section 3.4, design point"}
  dCq_dtheta: {value: -0.290, source: "section 3.4, design point"}
  dCq_dlambda: {value: -3.74e-3, source: "section 3.4, design point"}
  Cq: {value: 4.9e-2, source: "section 3.4, design point"}
  dCt_dtheta: {value: -2.1142, source: "section 3.4, design point"}
  dCt_dlambda: {value: -1.73e-3, source: "section 3.4, design point"}
  Ct: {value: 0.325, source: "section 3.4, design point"}
  tau_g: {value: 0.1, source: "section 3.4 (generator torque servo)"}
controller:
  K_PD: {value: -4.02508e-2, source: "ECN design, (3.18)"}
  tau_PD: {value: 14.254, source: "ECN design, (3.18)"}
  gain_schedule: null

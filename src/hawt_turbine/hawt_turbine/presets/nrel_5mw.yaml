# The NREL 5-MW reference turbine: Jonkman, Butterfield, Musial, Scott (2009), "Definition of a
# 5-MW Reference Wind Turbine for Offshore System Development", NREL/TP-500-38060 (cited below
# as TP-38060), with the pitch gain schedule of NREL's ROSCO DISCON.IN.
# Each value: {value, source}. Derived values state their derivation. The design point (V_w,
# theta_p, Cq, Ct and the four derivatives) is NOT typed in: hawt_turbine.presets computes it
# from the rotor table (hawt_turbine.operating_point.linearized_parameters) at `design.wind`,
# holding `design.power`, so the linearization and the table agree.
name: nrel_5mw
description: the NREL 5-MW reference turbine (Jonkman et al. 2009, NREL/TP-500-38060)
aero_table: nrel_5mw
design:
  wind: {value: 18.0, source: "mid full load (rated wind 11.2 m/s on this table, cut-out 25 m/s);
    steady pitch 15.1 deg, mid-range of ROSCO's gain schedule"}
  power: {value: P_nom, source: "the aerodynamic power held in full load: P_nom (the model has
    no drive-train losses; TP-38060's 94.4 % generator efficiency is not modelled)"}
parameters:
  m_t:
    value: 4.319e5
    source: "tower-top equivalent mass of the first fore-aft mode: rotor 110,000 kg + nacelle
      240,000 kg (TP-38060 table 1-1) + 33/140 of the tower's 347,460 kg (table
      1-1; 33/140: the modal mass share of a uniform cantilever under a tip mass, Rayleigh)
      = 431,900 kg"
  L_t: {value: 90.0, source: "hub height 90 m (TP-38060 table 1-1): the arm of the rotor about
    the tower base (tower top 87.6 m + 2.4 m)"}
  R_b: {value: 63.0, source: "rotor radius 63 m (TP-38060 table 1-1, rotor diameter 126 m)"}
  c_t:
    value: 1.790e6
    source: "m_t (2 pi f)^2 with the first tower fore-aft mode f = 0.324 Hz (TP-38060 table
      9-1, FAST 0.3240 Hz): 431,900 kg x (2.0358 rad/s)^2 = 1.790e6 N/m"
  k_t:
    value: 1.758e4
    source: "1 % of critical damping (TP-38060: structural-damping ratio 1 % of critical in all
      tower modes): 2 x 0.01 x sqrt(c_t m_t) = 1.758e4 N/(m/s)"
  c_d: {value: 8.67637e8, source: "drivetrain torsional spring 867,637,000 N m/rad (TP-38060
    table 5-1, slow shaft)"}
  k_d: {value: 6.215e6, source: "drivetrain torsional damper 6,215,000 N m/(rad/s) (TP-38060
    table 5-1)"}
  J_r: {value: 38759228.0, source: "rotor inertia about the low-speed shaft, 3 blades + hub,
    38,759,228 kg m^2 (TP-38060, the rotor's inertia about the shaft)"}
  J_g: {value: 5025497.444, source: "generator inertia 534.116 kg m^2 about the high-speed shaft
    (TP-38060 table 5-1) x gearbox ratio 97^2 = 5,025,497 kg m^2 slow-shaft equivalent"}
  rho: {value: 1.225, source: "air density 1.225 kg/m^3 (TP-38060's aerodynamic analyses; ROSCO WE_RhoAir)"}
  P_nom: {value: 5.0e6, source: "rated power 5 MW (TP-38060 table 1-1; ROSCO VS_RtPwr)"}
  Omega_r: {value: 1.2671090369, source: "rated rotor speed 12.1 rpm = 1.26711 rad/s (TP-38060
    table 1-1; ROSCO PC_RefSpd 122.90967 rad/s / 97)"}
  Omega_g: {value: 1.2671090369, source: "rated generator speed 1173.7 rpm / 97, slow shaft
    (TP-38060 table 1-1)"}
  tau_g: {value: 0.1, source: "choice: the thesis's generator servo time constant. The NREL
    converter is faster, but 0.1 s keeps the torque servo mode (10 rad/s) below the drive-train
    mode (14 rad/s) as in the thesis, and the RK4 step margin of the nonlinear plant the same"}
controller:
  # K_PD, tau_PD: derived by hawt_turbine.presets from the schedule at the design pitch.
  gain_schedule:
    source: "NREL/ROSCO, Examples/Test_Cases/NREL-5MW/DISCON.IN at commit
      ed1522a6cc8bde7543e682782861507fb45be55c (written by ROSCO 2.9.4 tuning, 07/01/24),
      Apache License 2.0, Copyright the Alliance for Sustainable Energy, LLC (NREL);
      PC_GS_angles [rad], PC_GS_KP [s], PC_GS_KI [-] unchanged. They act on the generator
      (high-speed shaft) speed error in rad/s; x gearbox_ratio for the slow shaft."
    gearbox_ratio: {value: 97.0, source: "gearbox ratio 97:1 (TP-38060 table 1-1; ROSCO
      WE_GearboxRatio)"}
    PC_GS_angles: [0.056789, 0.084492, 0.106018, 0.124332, 0.140807, 0.155903, 0.169931,
      0.183270, 0.196062, 0.208354, 0.220050, 0.231503, 0.242646, 0.253377, 0.263967,
      0.274233, 0.284343, 0.294292, 0.303997, 0.313626, 0.322957, 0.332260, 0.341319,
      0.350368, 0.359221, 0.368059, 0.376700, 0.385301, 0.393691, 0.402050]
    PC_GS_KP: [-0.019085, -0.016739, -0.014837, -0.013265, -0.011943, -0.010816, -0.009844,
      -0.008997, -0.008252, -0.007593, -0.007004, -0.006475, -0.005998, -0.005565, -0.005171,
      -0.004810, -0.004479, -0.004173, -0.003890, -0.003628, -0.003385, -0.003157, -0.002945,
      -0.002746, -0.002559, -0.002384, -0.002219, -0.002062, -0.001915, -0.001775]
    PC_GS_KI: [-0.008417, -0.007536, -0.006822, -0.006232, -0.005735, -0.005312, -0.004947,
      -0.004629, -0.004350, -0.004102, -0.003881, -0.003682, -0.003503, -0.003341, -0.003192,
      -0.003057, -0.002932, -0.002818, -0.002712, -0.002613, -0.002522, -0.002436, -0.002357,
      -0.002282, -0.002212, -0.002146, -0.002084, -0.002025, -0.001970, -0.001917]

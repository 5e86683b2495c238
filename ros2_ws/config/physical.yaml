# A physical turbine (issue 20; docs/physical_plant.md): the nonlinear rotor of the thesis's
# rotor table, an exact 0.2 s transport-delay pitch actuator, a mean wind of 18 m/s, and the
# estimators on the matching models: the exact delay, re-linearized at the operating point they
# find. The fine pitch is 0 rad (the table starts at -3 deg). A 40 % gain loss at 300 s.
name: physical
duration: 600.0
sample_time: 0.1
seed: 1
namespace: /wt01
pacing: fast
plant: {model: nonlinear}
actuator: {model: transport, delay: 0.2}
turbine: {aero_table: thesis_6mw}
controller: {pitch_min: 0.0}
wind:
  source: synthetic
  mean: 18.0
  turbulence_intensity: 0.1
faults:
  gain: {kind: abrupt, start: 300.0, value: 0.6}
  delay: {kind: none}
estimator_model: {actuator: transport, schedule: operating_point}
estimators:
  kf: {enabled: true}
  imm_gain: {enabled: true}
  imm_delay: {enabled: true}

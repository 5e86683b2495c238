# Default scenario (the demo's): 300 s of simulated time, standard measurement noise, an abrupt
# pitch-gain fault sigma 1 -> 2/3 at t = 150 s (one of three blade actuators lost, section 4.1).
# Every field not given takes its default from the schema: hawt_common.config.schema(), each
# section declared by the package that reads it (docs/reference/schema.md lists every field).
name: default
duration: 300.0
sample_time: 0.1
seed: 1
namespace: /wt01
pacing: fast
noise:
  enabled: true
  std_rotor_speed: 0.006
  std_acceleration: 0.011
wind:
  source: synthetic
  mean: 14.53
  turbulence_intensity: 0.1
faults:
  gain: {kind: abrupt, start: 150.0, value: 0.6666666666666666}
  delay: {kind: none}
estimators:
  kf: {enabled: true, config: wind_sigma, measurements: mimo, Q_vw: 0.08, Psi: 2.0e-4, detector: adaptive}
  imm_gain: {enabled: true, pi11: 0.999, Q_vw: 0.1}
  imm_delay: {enabled: true, pi11: 0.9995, Q_vw: 0.1}
  diagnosis: {enabled: true}   # the turbine's one diagnosis, fdi/diagnosis (docs/diagnosis.md)

# yaml-language-server: $schema=cdm-spec.schema.json
# measured-drive with two requirements, for `cdm vary` over the tolerances of the drive as built
# (docs/robustness.md): the nominal design has 21.5 deg of phase margin and Ms 4.3 on the drive as built.
name: drive-as-built
description: two-mass drive from a measured frequency response, with damping, lag, delay and requirements
plant:
  Jm: 4.016e-3       # motor inertia, kg m^2 (datasheet)
  omega_a: 115.86    # anti-resonance, rad/s (measured)
  omega_r: 152.27    # resonance, rad/s (measured)
  cs: 0.05           # shaft damping, N m s/rad
actuator:
  torque_lag_s: 0.0005   # torque loop as 1/(T s + 1)
  torque_max: 5.0        # N m, for cdm simulate
sensor:
  delay_s: 0.0002        # speed measurement delay
disturbance:
  load_torque: 0.5       # N m step on the load
requirements:
  phase_margin_min_deg: 17
  ms_max: 5

# yaml-language-server: $schema=cdm-spec.schema.json
# A drive as a drive engineer knows it: Jm from the datasheet, the anti-resonance
# and resonance from a frequency-response measurement, shaft damping, a torque
# loop of 0.5 ms, 0.2 ms of speed-measurement delay and a 5 N m torque limit.
# `cdm design` derives Jl and Ks, designs the paper's m-IPD for the ideal plant
# and reports `actual` (margins with the exact delay, step responses) and the
# response to a 0.5 N m load step. `cdm simulate` runs it in time:
#   cdm simulate specs/measured-drive.yaml --reference 100 --baseline pi
name: measured-drive
description: two-mass drive from a measured frequency response, with damping, lag, delay and a torque limit
plant:
  Jm: 4.016e-3       # motor inertia, kg m^2 (datasheet)
  omega_a: 115.86    # anti-resonance, rad/s (measured)
  omega_r: 152.27    # resonance, rad/s (measured); q = (omega_a/omega_r)^2
  cs: 0.05           # shaft damping, N m s/rad
  bl: 0.0            # load viscous friction, N m s/rad
actuator:
  torque_lag_s: 0.0005   # torque loop as 1/(T s + 1)
  torque_max: 5.0        # N m, for cdm simulate
sensor:
  delay_s: 0.0002        # speed measurement delay
disturbance:
  load_torque: 0.5       # N m step on the load

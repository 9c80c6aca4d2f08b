# yaml-language-server: $schema=cdm-spec.schema.json
# Paper 000, Fig. 9(d): q = 0.8. Well damped nominally, yet fragile: the phase
# margin is about 7.5 deg and Ms about 10.5, so this spec's requirement on the
# phase margin fails and `cdm design` exits 1, printing the report all the same.
name: paper-q0.8
plant:
  q: 0.8
target:
  rise_time: 4.5
requirements:
  phase_margin_min_deg: 30

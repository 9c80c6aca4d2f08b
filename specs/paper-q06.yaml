# yaml-language-server: $schema=cdm-spec.schema.json
# Paper 000, Fig. 9(c): q = 0.6. The step response still barely overshoots,
# but the negative Kd* costs robustness: phase margin about 22 deg, Ms about 3.6.
name: paper-q0.6
plant:
  q: 0.6
target:
  rise_time: 4.5

# yaml-language-server: $schema=cdm-spec.schema.json
# Paper 000, Fig. 9(a): q = 1/4, the bound of eq. (34) for the nominal ratios.
# (32) has the double root tau1 = tau2 = 5, and the gains are
# Kp* = 0.9375, Ki* = 0.1875, Kd* = 0.6875, Td* = 0.9375.
name: paper-q0.25
description: normalized two-mass model (13) at the feasibility bound
plant:
  q: 0.25
gamma: [2.5, 2, 2, 2]
target:
  rise_time: 6.0    # normalized time units (w_a = 1)

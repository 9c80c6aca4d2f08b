# yaml-language-server: $schema=cdm-loop.schema.json
# Paper 001, section 2.4: a 4th-order plant with a PID controller. `cdm solve`
# finds k2 = 0.5, k1 = 1, k0 = 0.2 and tau = 5 for the nominal ratios, giving
# P(s) = 0.25 s^5 + s^4 + 2 s^3 + 2 s^2 + s + 0.2.
name: pid-paper001
plant:
  num: [1]                   # Bp, highest power first
  den: [0.25, 1, 2, 1.5, 0]  # Ap
controller:
  Ac: [1, 0]                 # a number is fixed, a name is an unknown
  Bc: [k2, k1, k0]
gamma: [2.5, 2, 2, 2]

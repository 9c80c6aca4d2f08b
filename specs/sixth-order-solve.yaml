# yaml-language-server: $schema=cdm-loop.schema.json
# A 6th-order loop: paper 001's 4th-order plant with a second-order controller
# Ac = s^2 + l1 s + l0, Bc = k2 s^2 + k1 s + k0 and the nominal ratios. The request
# is determined (7 equations, 7 unknowns with a0 and tau); `cdm solve` lists the
# three real solutions of the consistency conditions, each with its stability.
name: sixth-order
plant:
  num: [1]
  den: [0.25, 1, 2, 1.5, 0]
controller:
  Ac: [1, l1, l0]
  Bc: [k2, k1, k0]
gamma: [2.5, 2, 2, 2, 2]

# a number with an underscore in a coefficient expression: Python would read 1_0 as 10
parameters: {m1: 1, m2: 1, k: 1}
plant:
  num: [k]
  den: [m1*m2, 0, 1_0*k*(m1 + m2), 0, 0]
controller:
  Ac: [1]
  Bc: [k1, k0]
gamma: [2.5, 2, 2]

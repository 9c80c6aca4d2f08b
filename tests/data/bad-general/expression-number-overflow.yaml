# 1e400 is no double, quoted or not: refused where it is written
parameters: {k: 1}
plant:
  num: ["k*1e400"]
  den: [1, 2, 1]
controller:
  Ac: [1]
  Bc: [k1, k0]
gamma: [2.5]

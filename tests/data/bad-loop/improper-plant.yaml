plant:
  num: [1, 2, 3]
  den: [1, 1]
controller:
  Ac: [1]
  Bc: [k0]
gamma: [2]

plant:
  num: [1]
  den: [1, 1]
controller:
  Ac: [1]
  Bc: [k0]
gamma: [2, bogus]

# A_c given as an empty list: the controller has no denominator
plant:
  num: [1]
  den: [1, 1, 0]
controller:
  Ac: []
  Bc: [k1, k0]
gamma: [2.5]

# B_c given as an empty list: the controller has no feedback polynomial
plant:
  num: [1]
  den: [1, 1, 0]
controller:
  Ac: [1, l0]
  Bc: []
gamma: [2.5, 2]

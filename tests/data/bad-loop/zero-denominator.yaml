plant:
  num: [1]
  den: [0, 0]
controller:
  Ac: [1]
  Bc: [1]

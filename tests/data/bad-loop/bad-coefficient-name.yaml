plant:
  num: [1]
  den: [1, 1]
controller:
  Ac: [1]
  Bc: ["2k"]
gamma: [2]

plant:
  num: [1]
  den: [1, 1]
  poles: [-1]
controller:
  Ac: [1]
  Bc: [k0]

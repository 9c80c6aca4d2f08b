plant:
  poles: ["-1+1j", -2]
controller:
  Ac: [1]
  Bc: [k0]
gamma: [2]

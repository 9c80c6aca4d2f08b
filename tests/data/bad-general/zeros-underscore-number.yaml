# complex() would read 1_0 as 10, which is refused everywhere else
plant:
  zeros: ["-1_0"]
  poles: [-1, -2]
  gain: 1
controller:
  Ac: [1]
  Bc: [k1, k0]
gamma: [2.5]

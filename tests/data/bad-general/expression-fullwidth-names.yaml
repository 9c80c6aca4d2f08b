# full-width letters: NFKC would fold them into k*m1
parameters: {k: 1, m1: 1}
plant:
  num: ["ｋ*ｍ１"]
  den: [1, 2, 1]
controller:
  Ac: [1]
  Bc: [k1, k0]
gamma: [2.5]

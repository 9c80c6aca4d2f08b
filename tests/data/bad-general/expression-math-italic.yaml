# MATHEMATICAL ITALIC SMALL K: NFKC would fold it into k
parameters: {k: 1}
plant:
  num: [1]
  den: [1, 2, "𝑘*1000"]
controller:
  Ac: [1]
  Bc: [k1, k0]
gamma: [2.5]

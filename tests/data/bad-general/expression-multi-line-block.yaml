# a block scalar over three lines: the error is located on the third
parameters: {m1: 1, m2: 1, k: 1}
plant:
  num: ["k"]
  den:
    - m1*m2
    - 0
    - |
      k*(m1 +
         m2)
         / $k
    - 0
    - 0
controller:
  Ac: [1]
  Bc: [k1, k0]
gamma: [2.5, 2, 2]

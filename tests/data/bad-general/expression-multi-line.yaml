# an expression over two lines: the error is located on the second
parameters: {m1: 1, m2: 1, k: 1}
plant:
  num: ["k"]
  den: ["m1*m2", 0, "k*(m1
        + m2 % 3)", 0, 0]
controller:
  Ac: [1]
  Bc: [k1, k0]
gamma: [2.5, 2, 2]

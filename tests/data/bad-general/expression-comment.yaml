# Python's parser would drop the comment and read k: the text must be what is evaluated
parameters: {k: 1}
plant:
  num: ["k # *1000"]
  den: [1, 2, 1]
controller:
  Ac: [1]
  Bc: [k1, k0]
gamma: [2.5]

# a call is not arithmetic: never evaluated
parameters: {k: 1}
plant:
  num: ["__import__('os').system('true')"]
  den: [1, 0, 0]
controller:
  Ac: [1]
  Bc: [k1, k0]
gamma: [2.5]

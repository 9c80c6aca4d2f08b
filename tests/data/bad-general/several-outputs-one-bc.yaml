# two outputs, one feedback polynomial
plant:
  den: [1, 0, -73.5, 0, 0]
  outputs:
    x:   {num: [1, 0, -73.5]}
    phi: {num: [-39.0625, 0, 0]}
controller:
  Ac: [1]
  Bc: [kx1, kx0]
gamma: [2.5, 2, 2]

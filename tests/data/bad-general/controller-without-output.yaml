# theta is not an output of the plant
plant:
  den: [1, 0, -73.5, 0, 0]
  outputs:
    x:   {num: [1, 0, -73.5]}
    phi: {num: [-39.0625, 0, 0]}
controller:
  Ac: [1]
  Bc:
    x:   [kx1, kx0]
    phi: [kp1, kp0]
    theta: [1]
gamma: [2.5, 2, 2]

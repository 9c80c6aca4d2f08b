plant:
  q: 0.5
controller: ip
gamma: [2.5, 2, 2]

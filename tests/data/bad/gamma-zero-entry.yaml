plant:
  q: 0.5
gamma: [2.5, 0, 2, 2]

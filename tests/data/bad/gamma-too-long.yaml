plant:
  q: 0.5
gamma: [2.5, 2, 2, 2, 2]

plant:
  q: 0.5
gamma: 2.5

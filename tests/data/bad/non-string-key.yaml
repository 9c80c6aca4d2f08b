1: 2
plant:
  q: 0.5

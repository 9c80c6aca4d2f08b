plant:
  q: 0.5
gama: [2.5, 2, 2, 2]

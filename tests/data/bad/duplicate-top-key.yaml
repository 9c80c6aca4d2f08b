plant:
  q: 0.5
plant:
  q: 0.6

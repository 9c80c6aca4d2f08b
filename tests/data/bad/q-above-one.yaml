plant:
  q: 1.2

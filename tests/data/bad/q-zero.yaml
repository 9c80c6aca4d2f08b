plant:
  q: 0

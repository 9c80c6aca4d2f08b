plant:
  q: 0.5
  Jm: 4.016e-3

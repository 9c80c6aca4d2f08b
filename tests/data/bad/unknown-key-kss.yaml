plant:
  Jm: 4.016e-3
  Jl: 2.4e-3
  Kss: 39.2

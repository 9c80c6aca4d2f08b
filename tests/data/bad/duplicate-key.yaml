plant:
  Jm: 4.016e-3
  Jl: 2.4e-3
  Ks: 39.2
  Jm: 5e-3

plant:
  Jm: heavy
  Jl: 2.4e-3
  Ks: 39.2

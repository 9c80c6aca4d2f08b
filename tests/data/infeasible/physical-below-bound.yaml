# Jm/(Jm+Jl) = 0.1: a heavy load, below the bound of eq. (34)
plant:
  Jm: 1e-3
  Jl: 9e-3
  Ks: 10

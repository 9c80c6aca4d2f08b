# Jm = 5e-324, the smallest subnormal double: Ks/Jm and w_r overflow, q underflows (exit 3).
plant:
  Jm: 5e-324
  Jl: 2.4e-3
  Ks: 39.2
controller: ip

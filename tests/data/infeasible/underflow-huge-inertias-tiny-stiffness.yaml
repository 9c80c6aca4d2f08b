# Jm = Jl = 1e300 with Ks = 1e-300: Ks/Jl underflows to 0, so w_a = w_r = 0 (exit 3).
plant:
  Jm: 1e300
  Jl: 1e300
  Ks: 1e-300

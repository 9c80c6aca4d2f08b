# gamma_1 = 1e300: the coefficients of (A.8), products of powers of the ratios, leave floating point (exit 3).
plant:
  Jm: 4.016e-3
  Jl: 2.4e-3
  Ks: 39.2
gamma: [1e300, 2, 2, 2]

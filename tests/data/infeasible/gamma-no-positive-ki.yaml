# 4/(g3 g2^2 g1) > 1: no tau gives a positive Ki* (eqs. 29-31)
plant:
  q: 0.9
gamma: [1, 1, 2, 8]

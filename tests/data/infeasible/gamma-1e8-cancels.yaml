# gamma = [1e8, 1e8, 1e8, 1e8] at q = 0.9: a_4 = 1e-17 of (19) is q + Kd*, so Kd* = -0.9 and a_4 cancels to 0
# in the rebuilt loop; the numbers leave floating point (exit 3), not a failed internal check (exit 4).
plant:
  q: 0.9
gamma: [1e8, 1e8, 1e8, 1e8]

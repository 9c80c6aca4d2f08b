# yaml-language-server: $schema=cdm-loop.schema.json
# A target polynomial instead of gamma and tau (CDMTOOL's a2c, its manual
# vector): the plant s^2 (s^2 + 1) with a third-order controller. P = lambda *
# target with lambda unknown (add `a0:` to fix P(0)); `cdm solve` gives
# lambda = 32/31, Ac = [1/496, 1/31, 127/496, 1], Bc = [897/496, 33/31, 32/31, 6.4/31].
name: target-polynomial
plant:
  num: [1]
  den: [1, 0, 1, 0, 0]
controller:
  Ac: [l3, l2, l1, 1]
  Bc: [k3, k2, k1, k0]
target_polynomial: [0.001953125, 0.03125, 0.25, 1, 2, 2, 1, 0.2]  # 2^-9, 2^-5, 2^-2, 1, 2, 2, 1, 0.2

# an improper plant (s^2 + 2 s + 3)/(s + 1) with Ac = s, Bc = 1: P = 2 s^2 + 3 s + 3, and the response to a
# disturbance at the plant input, y/d = Ac Bp/P = s (s^2 + 2 s + 3)/P, is improper; cdm loop reports it
plant:
  num: [1, 2, 3]
  den: [1, 1]
controller:
  Ac: [1, 0]
  Bc: [1]

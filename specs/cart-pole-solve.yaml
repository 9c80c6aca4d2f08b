# yaml-language-server: $schema=cdm-loop.schema.json
# One input, two measured outputs: the inverted pendulum on a cart of cdmtb's
# samples/example_cartpole.py (CDM book, section 4.1), with the cart
# acceleration u as input: x = u/s^2 and phi = -39.0625 u/(s^2 - 73.5).
# P = Ac Ap + Bc_x B_x + Bc_phi B_phi; the sample's ratios [2.5, 4, 4] and
# tau = 1.5. `cdm solve` gives kx1 = -4.0312, kx0 = -2.6875, kp1 = -0.78587,
# kp0 = -6.5015 (the sample's l1, l0, -k1, -k0) and Ba = -2.6875.
name: cart-pole
plant:
  den: [1, 0, -73.5, 0, 0]          # Ap = s^2 (s^2 - 73.5)
  outputs:                          # one numerator per measured output; the reference acts on the first
    x:   {num: [1, 0, -73.5]}
    phi: {num: [-39.0625, 0, 0]}
controller:
  Ac: [1]
  Bc:
    x:   [kx1, kx0]
    phi: [kp1, kp0]
gamma: [2.5, 4, 4]
tau: 1.5

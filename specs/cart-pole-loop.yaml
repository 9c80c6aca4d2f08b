# yaml-language-server: $schema=cdm-loop.schema.json
# The solved cart-pole of cart-pole-solve.yaml analysed by `cdm loop`: the loop
# broken at the plant input, L = (Bc_x B_x + Bc_phi B_phi)/(Ac Ap), its
# margins (conditionally stable: a lower gain margin too), the response of x,
# phi and u to a unit step of the x reference, and to a unit step
# disturbance at the plant input.
name: cart-pole-loop
plant:
  den: [1, 0, -73.5, 0, 0]
  outputs:
    x:   {num: [1, 0, -73.5]}
    phi: {num: [-39.0625, 0, 0]}
controller:
  Ac: [1]
  Bc:
    x:   [-4.031242126480226, -2.6874947509868172]
    phi: [-0.7858664651045609, -6.501510976736376]

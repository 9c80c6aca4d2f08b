# yaml-language-server: $schema=cdm-loop.schema.json
# The two-inertia drive in SI units (Jm = 4.016e-3, Jl = 2.921e-3 kg m^2,
# Ks = 39.21 N m/rad), motor speed over torque:
#   Bp/Ap = (s^2/Jm + Ks/(Jm Jl)) / (s^3 + Ks (1/Jm + 1/Jl) s),
# with Ac = s and a PID Bc. The plant fixes a3/a1 = Jl/Ks, so
# tau = gamma_1 sqrt(gamma_2 Jl/Ks) = 30.52 ms; `cdm solve` gives the same
# answer in any time or gain unit.
name: two-inertia-si
plant:
  num: [249.00398406374504, 0, 3342501.2718724557]
  den: [1, 0, 23186.931322979224, 0]
controller:
  Ac: [1, 0]
  Bc: [k2, k1, k0]
gamma: [2.5, 2, 2]

# Jm given in g cm^2 (40160 g cm^2 = 4.016e-3 kg m^2) beside Jl in kg m^2: q = 1 - 6e-8,
# a phase margin of about 1.7e-6 deg and Ms about 4.7e7. Degenerate: exit 1 with the unit named.
plant:
  Jm: 40160
  Jl: 2.4e-3
  Ks: 39.2
target:
  rise_time: 0.05

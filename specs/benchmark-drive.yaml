# yaml-language-server: $schema=cdm-spec.schema.json
# A physical two-mass drive: motor, elastic shaft, load. cdm normalizes it
# (q = 0.626, w_a = 128 rad/s), designs the m-IPD controller for the nominal
# ratios and reports the physical gains (15)-(18) and times in seconds.
# Numbers in exponent form (4.016e-3) are read as numbers.
name: benchmark-drive
description: laboratory two-mass drive with a flexible coupling
plant:
  Jm: 4.016e-3   # kg m^2
  Jl: 2.4e-3     # kg m^2
  Ks: 39.2       # N m/rad
gamma: [2.5, 2, 2, 2]
target:
  rise_time: 0.05   # s, load speed
requirements:
  overshoot_max_pct: 2
  phase_margin_min_deg: 15

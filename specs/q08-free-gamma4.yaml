# yaml-language-server: $schema=cdm-spec.schema.json
# Paper 000's first remedy for the fragile q = 0.8 design: keep gamma_1..gamma_3
# nominal and let gamma_4 follow from tau, which is then chosen for the wanted
# load rise time. A slower rise (7.5 instead of 4.1) buys a phase margin of about
# 67 deg instead of 7.5 deg, and Ms 1.04 instead of 10.5; see also `cdm tune`.
name: q0.8-free-gamma4
plant:
  q: 0.8
controller: m-ipd
free: [gamma4]
gamma: [2.5, 2, 2]
target:
  rise_time: 7.5
requirements:
  phase_margin_min_deg: 30
  overshoot_max_pct: 2

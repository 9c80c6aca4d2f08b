# yaml-language-server: $schema=cdm-spec.schema.json
# Paper 000, Fig. 9(b): q = 0.4. tau1 exceeds tau_max, so tau2 is used; Kd* turns
# slightly negative and the phase margin is still comfortable (about 52 deg).
name: paper-q0.4
plant:
  q: 0.4
target:
  rise_time: 5.0
requirements:
  overshoot_max_pct: 1
  phase_margin_min_deg: 45

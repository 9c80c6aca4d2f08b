plant:
  q: 0.5
requirements:
  phase_margin_deg: 30

plant:
  q: 0.5
requirements:
  overshoot_max_pct: -1

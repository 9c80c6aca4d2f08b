# Quotes that would close an attribute, a comment that would close an HTML or SVG comment,
# a CDATA end and entities that must stay literal: --> ]]> &amp; &lt;b&gt; </pre></section>
name: "\"'><img src=x onerror=alert(1)> --> ]]>"
description: "a' onmouseover='alert(2)' b=\" & &amp; &lt;script&gt; <!-- <title>not a title</title>"
plant:
  Jm: 4.016e-3
  omega_a: 115.86
  omega_r: 152.27
  cs: 0.05
actuator:
  torque_lag_s: 0.0005
sensor:
  delay_s: 0.0002
target:
  rise_time: 0.05
requirements:
  overshoot_max_pct: 2
  phase_margin_min_deg: 30

plant:
  q: 0.5
target:
  rise_time: 4
  output: torque

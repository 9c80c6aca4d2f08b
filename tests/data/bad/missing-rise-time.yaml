plant:
  q: 0.5
target:
  output: load

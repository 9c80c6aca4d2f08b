plant:
  Jm: [1, 2
  Jl: 3

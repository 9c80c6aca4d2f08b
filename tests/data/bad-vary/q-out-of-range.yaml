# args: --param q=-10%:+50%
# error: the change would take the drive outside its range at q +50 %: q = 1.2 lies outside (0, 1)
plant: {q: 0.8}

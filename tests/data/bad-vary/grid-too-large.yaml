# args: --param Jm=-10%:+10% --param Jl=-10%:+10% --param Ks=-10%:+10% --points 1000
# error: the grid has 1000^3 = 1,000,000,000 rows, more than 1,000,000; give fewer points or use samples
plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}

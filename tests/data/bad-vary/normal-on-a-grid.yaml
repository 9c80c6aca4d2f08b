# args: --param Jl=normal:5%
# error: a normal distribution needs samples (Monte-Carlo); a grid takes (low, high)
plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}

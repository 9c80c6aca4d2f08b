# args: --param delay_s=0:+100%
# error: --param delay_s: its nominal value is 0, so relative changes cannot move it; give it a non-zero value in the spec
plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}

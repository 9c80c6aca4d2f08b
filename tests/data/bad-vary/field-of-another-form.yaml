# args: --param omega_a=-10%:+10%
# error: --param omega_a: this spec's plant is given by Jm, Jl, Ks (and the drive as built by cs, bl, torque_lag_s, delay_s)
plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}
sensor: {delay_s: 1.0e-4}

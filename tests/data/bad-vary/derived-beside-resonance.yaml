# args: --param Jl=-10%:+10% --param omega_r=-5%:+5%
# error: params: Jl and Ks of a measured spec are derived from its resonances; vary them or J, omega_a, omega_r (f_a_hz, f_r_hz), not both
plant: {Jm: 4.016e-3, omega_a: 115.86, omega_r: 152.27}

# args: --param omega_a=-10%:+40%
# error: the change would take the drive outside its range at omega_a +40 %: the anti-resonance 162.204 rad/s reaches the resonance 152.27 rad/s
plant: {Jm: 4.016e-3, omega_a: 115.86, omega_r: 152.27}

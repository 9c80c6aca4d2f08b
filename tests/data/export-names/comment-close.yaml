# A name that closes the C comment and defines code after it.
name: "x */ int injected = 1; double cdm_speed_step(void); /*"
plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}
actuator: {torque_max: 5.0}

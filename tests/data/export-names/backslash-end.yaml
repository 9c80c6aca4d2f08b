# A name ending in a backslash: a line splice in C, an escape in a Python string.
name: "drive \\"
plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}
actuator: {torque_max: 5.0}

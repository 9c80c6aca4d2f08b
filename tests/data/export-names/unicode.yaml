# Non-ASCII letters, a right-to-left override and a character beyond the BMP.
name: "Antrieb ü \u202e gnirts \U0001F600"
plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}
actuator: {torque_max: 5.0}

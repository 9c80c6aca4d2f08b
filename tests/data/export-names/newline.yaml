# A name with line breaks: a newline ends a Python comment, U+2028 is a line break to some readers.
name: "drive\nINJECTED = 1\n#define cdm_speed_step evil\u2028INJECTED = 2"
plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}
actuator: {torque_max: 5.0}

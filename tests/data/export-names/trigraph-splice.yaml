# A trigraph ??/ is a backslash in C99: at the end of a line it would splice the next one; a
# backslash itself would too.
name: "drive ??/"
description: "and a backslash at the end \\"
plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}
actuator: {torque_max: 5.0}

# A name that closes a Python docstring and runs code at import.
name: "\"\"\"; import os; INJECTED = os.getcwd(); \"\"\""
plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}
actuator: {torque_max: 5.0}

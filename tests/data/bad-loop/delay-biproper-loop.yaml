# L = (s + 1)/(s + 2) e^{-0.1 s} is biproper: its closed loop is of neutral type.
plant: {num: [1, 1], den: [1, 2]}
controller: {Ac: [1], Bc: [1]}
delay_s: 0.1

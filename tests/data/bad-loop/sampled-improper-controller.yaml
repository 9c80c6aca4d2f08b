# Tustin's rule on the PD controller s + 1 gives a non-causal C(z).
plant: {num: [1], den: [1, 1, 0]}
controller: {Ac: [1], Bc: [1, 1]}
sample_time_s: 0.01

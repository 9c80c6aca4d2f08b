# A delay inside a sampled loop: refused, not one of the two silently dropped.
plant: {num: [2], den: [1, 3, 2, 0]}
controller: {Ac: [1], Bc: [1]}
delay_s: 0.1
sample_time_s: 0.01

# A zero-order hold of s^2/(s + 1) does not exist.
plant: {num: [1, 0, 0], den: [1, 1]}
controller: {Ac: [1, 0, 0], Bc: [1]}
sample_time_s: 0.01

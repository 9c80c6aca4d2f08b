plant:
  num: [1]
  den: [1, 1, 0]
  disturbances: {load: {num: [1]}}
controller: {Ac: [1, 2], Bc: [1]}
sample_time_s: 0.01

plant:
  den: [1, 1, 0]
  outputs: {x: {num: [1]}, v: {num: [1, 0]}}
controller: {Ac: [1, 1], Bc: {x: [1], v: [1]}}
delay_s: 0.1

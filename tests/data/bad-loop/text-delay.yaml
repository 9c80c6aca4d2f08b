plant: {num: [2], den: [1, 0]}
controller: {Ac: [1], Bc: [1]}
delay_s: "0.3"

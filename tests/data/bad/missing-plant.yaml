name: no plant here
gamma: [2.5, 2, 2, 2]

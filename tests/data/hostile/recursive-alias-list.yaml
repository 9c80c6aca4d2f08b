# a list that contains itself
plant:
  q: 0.6
gamma: &g [2.5, 2, *g]

# A design plant with controller polynomials: a loop spec, refused by every command alike.
plant:
  q: 0.5
controller:
  Ac: [1, 0]
  Bc: [1, 1]

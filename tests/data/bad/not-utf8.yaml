name: café
plant:
  q: 0.5

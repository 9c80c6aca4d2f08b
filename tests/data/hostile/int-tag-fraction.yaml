plant:
  q: !!int 0.6

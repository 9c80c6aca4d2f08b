plant:
  q: !!float nope

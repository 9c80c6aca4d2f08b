plant:
  q: !pi 3.14

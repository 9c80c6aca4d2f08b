plant:
  q: 0.5
controller: pid

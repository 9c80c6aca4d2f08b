plant:
  q: 0.5
controller: i-pd
free: [gamma4]

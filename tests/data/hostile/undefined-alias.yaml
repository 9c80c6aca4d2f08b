plant:
  q: *nowhere

plant:
  q: 1e99999

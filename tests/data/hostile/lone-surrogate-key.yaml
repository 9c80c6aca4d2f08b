plant:
  q: 0.6
"\udfff": 1

# A loop plant (num/den) without its controller: every command and load_spec say the same.
plant:
  num: [1]
  den: [1, 2, 1]

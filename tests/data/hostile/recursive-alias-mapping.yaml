# a mapping that contains itself
plant: &p
  q: 0.6
  again: *p

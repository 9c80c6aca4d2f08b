# q = 0.2 is below the bound 1/4 of eq. (34) for the nominal ratios
plant:
  q: 0.2

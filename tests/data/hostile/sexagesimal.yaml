# YAML 1.1 read 1:30 as 90; in YAML 1.2 it is a string
plant:
  q: 1:30

# YAML 1.1 read on as true; in YAML 1.2 it is a string
plant: on

# yes is a YAML 1.1 boolean, not a 1.2 one
plant:
  q: 0.6
name: !!bool yes

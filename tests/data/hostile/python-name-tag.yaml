plant:
  q: 0.6
name: !!python/name:os.system

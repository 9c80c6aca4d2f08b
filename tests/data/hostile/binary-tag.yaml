plant:
  q: 0.6
name: !!binary aGVsbG8=

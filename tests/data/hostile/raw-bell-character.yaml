plant:
  q: 0.6
name: ring  bell

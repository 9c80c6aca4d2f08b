plant:
  q: 0.6
name: "drive \ud800"

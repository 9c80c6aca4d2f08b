# a note target: {rise_time: 1e-9}
name: drive
plant:
  q: 0.6

name: drive
description: two-mass drive target: {rise_time: 1e-9}
plant:
  q: 0.6

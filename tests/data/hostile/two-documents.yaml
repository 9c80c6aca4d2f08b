plant:
  q: 0.6
---
plant:
  q: 0.4

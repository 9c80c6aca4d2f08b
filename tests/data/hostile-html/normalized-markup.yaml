# A normalized plant whose name is markup for the figures' titles as well: </title></svg><script>
name: "</title></svg><script>alert(3)</script><svg>"
plant:
  q: 0.6

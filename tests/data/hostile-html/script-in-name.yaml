# The name and description end an element and open a script: the page must show them as text.
name: "<script>alert('name')</script>"
description: "</svg></figure><script>document.title='owned'</script><svg onload=alert(1)>"
plant:
  Jm: 4.016e-3
  Jl: 2.4e-3
  Ks: 39.2
requirements:
  phase_margin_min_deg: 15

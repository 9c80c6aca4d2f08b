# yaml-language-server: $schema=cdm-loop.schema.json
# The controller of acc-benchmark.yaml, scaled to l0 = 1 as cdmtb's g2c
# prints it, analysed by `cdm loop`: margins (PM 36.98 deg, GM 7.06 dB), the
# peak control effort for a unit reference step (0.0839), the response of
# the position of m2 to a unit step force at the plant input, and to the
# benchmark's unit impulse of force on m2 (w2): peak |u| 0.781, the sample's umax.
name: acc-benchmark-loop
parameters: {m1: 1, m2: 1, k: 1}
plant:
  num: ["k"]
  den: ["m1*m2", 0, "k*(m1 + m2)", 0, 0]
  disturbances:        # the benchmark's disturbance w2, a force on m2: B_d = k (m1/k s^2 + 1)
    w2: {num: ["m1", 0, "k"]}
controller:
  Ac: [0.018751164134380768, 0.31381080472827333, 0.8377964039278685, 1.0]
  Bc: [0.3421199311399777, -0.33246881074734014, 0.5512499799182331, 0.09111569916003864]

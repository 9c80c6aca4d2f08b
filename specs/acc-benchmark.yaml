# yaml-language-server: $schema=cdm-loop.schema.json
# The ACC robust-control benchmark of cdmtb's samples/example_acc.py (CDM book,
# section 4.3): two masses and a spring, force on m1, position of m2
# measured. The plant m1 m2/k s^4 + (m1 + m2) s^2 over 1 is written times k,
# so that the closed loop is affine in k. Design "CDM-4 (modified)" of the
# sample. `cdm solve` designs it at the nominal parameters;
# `cdm vary specs/acc-benchmark.yaml --param k --range=-50%,+100% --stability-range`
# holds that controller for k from 0.5 to 2 and gives the exact interval of k
# with a stable loop, 0.4711 < k < 2.680.
name: acc-benchmark
parameters: {m1: 1, m2: 1, k: 1}
plant:
  num: ["k"]
  den: ["m1*m2", 0, "k*(m1 + m2)", 0, 0]
controller:
  Ac: [l3, l2, l1, l0]
  Bc: [k3, k2, k1, k0]
gamma: [2.0, 2.5, 1.5, 1.5, 1.5, 6]
tau: 6.05

# yaml-language-server: $schema=cdm-loop.schema.json
# The two-mass m-IPD design (paper 000) posed as a general CDM problem:
# plant (s^2 + 1)/(q s^3 + s) at q = 0.6, controller Ac = Td s^2 + s,
# Bc = Kd s^2 + Kp s + Ki. The consistency condition is eq. (32); its root
# tau1 = 10.29 is dropped (a0 < 0), tau2 = 3.765 gives the gains of cdm design.
name: two-mass-q0.6
plant:
  zeros: ["+1j", "-1j"]
  poles: [0, "+1.2909944487358056j", "-1.2909944487358056j"]
  gain: 1.6666666666666667   # 1/q
controller:
  Ac: [Td, 1, 0]
  Bc: [Kd, Kp, Ki]
gamma: [2.5, 2, 2, 2]

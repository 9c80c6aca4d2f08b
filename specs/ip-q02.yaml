# yaml-language-server: $schema=cdm-spec.schema.json
# q = 0.2 is below the m-IPD bound of eq. (34); the IP controller, the paper's
# reference for small q, covers it. It assigns gamma_1 and gamma_2; tau and
# gamma_3 = (1 + Ki*)/(gamma_2 q) are forced.
name: ip-q0.2
plant:
  q: 0.2
controller: ip
gamma: [2.5, 2]

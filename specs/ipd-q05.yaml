# yaml-language-server: $schema=cdm-spec.schema.json
# The I-PD controller (m-IPD without the filter, Td = 0) assigns gamma_1..gamma_3;
# tau is forced to gamma_1 sqrt(gamma_2) = 3.54.
name: ipd-q0.5
plant:
  q: 0.5
controller: i-pd
gamma: [2.5, 2, 2]

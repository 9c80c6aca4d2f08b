# yaml-language-server: $schema=cdm-loop.schema.json
# The solved PID loop of paper 001, section 2.4, analysed by `cdm loop`:
# gamma = [2.5, 2, 2, 2], tau = 5, margins, Ms, Mt and the reference step.
name: pid-paper001-loop
plant:
  num: [1]
  den: [0.25, 1, 2, 1.5, 0]
controller:
  Ac: [1, 0]
  Bc: [0.5, 1, 0.2]

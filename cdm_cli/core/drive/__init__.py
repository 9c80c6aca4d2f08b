"""The two-mass drive: normalization and m-IPD design (paper 000), families, tuning, sweeps, varied plants,
and the drive as built (damping, lag, delay, torque limit): its loop, responses, simulation, baseline,
sampled controller and identification."""

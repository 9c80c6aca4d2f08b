"""CDM polynomials: characteristic ratios, targets, analysis, certified roots, sensitivity, the gamma_1 search."""

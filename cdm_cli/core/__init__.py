"""Pure numerics: no I/O, no printing, nothing of cdm_cli but errors."""

"""Numerics shared by every domain: loop margins, refined maxima and exits, the matrix exponential."""

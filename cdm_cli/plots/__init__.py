"""Results -> matplotlib figures (Agg backend), saved as PNG or SVG. Computes nothing.

`figures` holds the shared helpers and the figures of the poly, drive and general commands; `drive`,
`identify` and `reproduction` the figures of `cdm simulate`, `cdm identify` and `cdm reproduce`.
"""

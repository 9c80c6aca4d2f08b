"""The bounds the commands and the API share, written once (standard library only, so that the
command line can read them for its options without importing the API)."""

MAX_ORDER = 30  # the highest polynomial degree any command accepts
MAX_SWEEP_POINTS = 1_000_000  # points of a sweep, bounded before allocating
MAX_VARY_POINTS = 10_000  # variations of a plant parameter
MAX_VARY_WORK = 100_000  # points x order of P: what one cdm vary on a loop spec may take on
SECONDS_PER_WORK = 0.004  # s per point and unit of order, measured: 200 points of order 50 in 38 s

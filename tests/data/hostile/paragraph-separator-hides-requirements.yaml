name: drive
plant: {q: 0.6} requirements: {overshoot_max_pct: 0}

plant: !!set {q: 0.6}

# expect-key: simulation.seed
# expect-text: ≥ 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
simulation: {seed: -1}

# expect-key: simulation.trials
# expect-text: integer
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
simulation: {trials: 0}

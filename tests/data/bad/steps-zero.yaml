# expect-key: simulation.steps
# expect-text: integer
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
simulation: {steps: 0}

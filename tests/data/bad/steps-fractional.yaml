# expect-key: simulation.steps
# expect-text: not an integer
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
simulation: {steps: 1.5}

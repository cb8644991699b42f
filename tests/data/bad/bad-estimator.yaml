# expect-key: simulation.estimator
# expect-text: crlb
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
simulation: {estimator: kalman}

# expect-key: simulation.bound
# expect-text: true or false
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
simulation: {estimator: ekf, bound: maybe}

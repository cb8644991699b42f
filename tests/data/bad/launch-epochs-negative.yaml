# expect-key: simulation.launch_epochs
# expect-text: an epoch count ≥ 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
simulation: {estimator: ekf, launch_epochs: -1}

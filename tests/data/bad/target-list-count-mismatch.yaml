# expect-key: uavs.target
# expect-text: expected 3 target positions
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
  target: [[10, 0], [0, 10]]

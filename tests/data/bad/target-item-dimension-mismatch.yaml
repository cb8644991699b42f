# expect-key: uavs.target[1]
# expect-text: UAV 2
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
  target: [[10, 0], [10], [10, 10]]

# expect-key: uavs.target[2]
# expect-text: coincides with UAV 1
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
  target: [[10, 0], [0, 10], [10, 0]]

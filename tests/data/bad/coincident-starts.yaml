# expect-key: uavs.start[3]
# expect-text: coincides with UAV 2
uavs:
  start: [[2, 0], [2, -2], [2, 2], [2, -2]]

# expect-key: uavs.start[1]
# expect-text: UAV 2
dimension: 3
uavs:
  start: [[2, 0, 1], [2, -2], [2, 2, 1]]

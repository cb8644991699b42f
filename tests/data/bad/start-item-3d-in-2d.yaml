# expect-key: uavs.start[2]
# expect-text: UAV 3
uavs:
  start: [[2, 0], [2, -2], [2, 2, 1]]

# expect-key: uavs.start[1]
# expect-text: UAV 2
uavs:
  start: [[2, 0], 5, [2, 2]]

# expect-key: uavs.start
# expect-text: at least 3 UAVs
uavs:
  start: [[2, 0], [2, -2]]

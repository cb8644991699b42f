# expect-key: uavs.start
# expect-text: at least 2 UAVs
uavs:
  start: [[2, 0]]

# expect-key: uavs.start[2][1]
# expect-text: finite
uavs:
  start: [[2, 0], [2, -2], [2, -.inf]]

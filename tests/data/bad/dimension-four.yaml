# expect-key: dimension
# expect-text: 2 or 3
dimension: 4
uavs:
  start: [[2, 0], [2, -2], [2, 2]]

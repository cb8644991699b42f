# expect-key: version
# expect-text: version
version: 2
uavs:
  start: [[2, 0], [2, -2], [2, 2]]

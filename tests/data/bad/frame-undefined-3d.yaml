# expect-key: uavs.start
# expect-text: the relative frame is undefined at the start
dimension: 3
uavs:
  start: [[2, 0, 0], [4, 0, 0], [0, 2, 0]]

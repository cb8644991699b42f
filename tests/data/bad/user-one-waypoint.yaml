# expect-key: user.path
# expect-text: at least 2
user: {path: [[0, 0]], speed: 0.5}
uavs:
  start: [[2, 0], [2, -2], [2, 2]]

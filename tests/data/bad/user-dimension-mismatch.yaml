# expect-key: user
# expect-text: 2 coordinates
user: [0, 0, 0]
uavs:
  start: [[2, 0], [2, -2], [2, 2]]

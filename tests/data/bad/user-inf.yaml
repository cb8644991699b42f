# expect-key: user[0]
# expect-text: finite
user: [.inf, 0]
uavs:
  start: [[2, 0], [2, -2], [2, 2]]

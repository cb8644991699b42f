# expect-key: uavs.start[0]
# expect-text: coincides with the user
user: [2, 0]
uavs:
  start: [[2, 0], [2, -2], [2, 2]]

# expect-key: user
# expect-text: inside obstacle
user: [0, 0]
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
obstacles:
  - {min: [-1, -1], max: [1, 1]}

# expect-key: user.path[1]
# expect-text: crosses obstacles[0]
user: {path: [[0, 0], [30, 0]], speed: 0.5}
uavs:
  start: [[2, -8], [2, -10], [2, -12]]
  target: [[45, 0], [0, 45], [-45, 0]]
obstacles:
  - {min: [10, -3], max: [12, 3]}

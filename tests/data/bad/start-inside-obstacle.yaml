# expect-key: uavs.start[1]
# expect-text: inside obstacle 1
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
obstacles:
  - {min: [1, -3], max: [3, -1]}

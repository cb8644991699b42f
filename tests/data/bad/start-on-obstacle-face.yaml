# expect-key: uavs.start[2]
# expect-text: inside obstacle 1
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
obstacles:
  - {min: [2, 2], max: [3, 3]}

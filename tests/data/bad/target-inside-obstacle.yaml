# expect-key: uavs.target[0]
# expect-text: inside obstacle 1
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
obstacles:
  - {min: [40, -5], max: [50, 5]}

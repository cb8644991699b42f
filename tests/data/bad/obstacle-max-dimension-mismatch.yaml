# expect-key: obstacles[0].max
# expect-text: max corner
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
obstacles:
  - {min: [10, 10], max: [12, 12, 12]}

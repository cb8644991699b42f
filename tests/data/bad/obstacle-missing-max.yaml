# expect-key: obstacles[0].max
# expect-text: required key missing
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
obstacles:
  - {min: [10, 10]}

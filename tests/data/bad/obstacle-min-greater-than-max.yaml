# expect-key: obstacles[1]
# expect-text: min > max
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
obstacles:
  - {min: [-26, 4], max: [-20, 12]}
  - {min: [18, 6], max: [12, 12]}

# expect-key: obstacles[0].mn
# expect-text: unknown key
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
obstacles:
  - {mn: [10, 10], max: [12, 12]}

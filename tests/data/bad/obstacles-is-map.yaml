# expect-key: obstacles
# expect-text: list of boxes
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
obstacles: {min: [10, 10], max: [12, 12]}

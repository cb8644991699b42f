# expect-key: uavs.start[2]
# expect-text: from obstacle 1 (obstacles[0]); expected at least control.obstacle_distance = 5 m
uavs:
  start: [[2, 0], [2, -2], [2, 6]]
obstacles:
  - {min: [-5, 8], max: [5, 10]}

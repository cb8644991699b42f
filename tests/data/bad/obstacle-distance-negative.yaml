# expect-key: control.obstacle_distance
# expect-text: greater than 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control: {obstacle_distance: -5}

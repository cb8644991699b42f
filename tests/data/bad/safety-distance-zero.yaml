# expect-key: control.safety_distance
# expect-text: greater than 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control: {safety_distance: 0}

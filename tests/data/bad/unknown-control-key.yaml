# expect-key: control.max_speed
# expect-text: allowed keys
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control: {max_speed: 2}

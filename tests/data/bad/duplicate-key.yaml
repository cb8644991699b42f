# expect-key: control.speed
# expect-text: duplicate key
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control:
  speed: 1.0
  dt: 0.1
  speed: 2.0

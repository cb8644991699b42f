# expect-key: control.speed
# expect-text: null
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control:
  speed:

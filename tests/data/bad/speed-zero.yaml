# expect-key: control.speed
# expect-text: greater than 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control: {speed: 0}

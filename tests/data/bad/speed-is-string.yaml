# expect-key: control.speed
# expect-text: expected a speed
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control: {speed: fast}

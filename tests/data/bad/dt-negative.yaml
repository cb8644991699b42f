# expect-key: control.dt
# expect-text: greater than 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control: {dt: -0.1}

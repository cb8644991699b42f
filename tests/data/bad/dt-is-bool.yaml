# expect-key: control.dt
# expect-text: expected a time step
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control: {dt: yes}

# expect-key: control.speed
# expect-text: quoted string
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
control: {speed: "1.0"}

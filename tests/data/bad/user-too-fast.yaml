# expect-key: user.speed
# expect-text: below control.speed
user: {path: [[0, 0], [30, 0]], speed: 1.5}
uavs:
  start: [[2, 0], [2, -2], [2, 2]]

# expect-key: colour
# expect-text: unknown key
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
colour: red

# expect-key: uavs.start[1]
# expect-text: from the user; expected at least control.safety_distance
uavs:
  start: [[2, 0], [0, 0.2], [2, 2]]

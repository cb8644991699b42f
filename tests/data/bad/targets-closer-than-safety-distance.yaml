# expect-key: uavs.target[2]
# expect-text: is 0.3 m from UAV 2's; expected at least control.safety_distance = 0.5 m
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
  target: [[10, 0], [0, 10], [0.3, 10]]

# expect-key: uavs.reference
# expect-text: UAV 3's target and UAV 2's lie on one line through the origin
dimension: 3
uavs:
  start: [[2, 0, 1], [2, 2, 1], [4, 1, 1]]
  target: [[3, 0, 0], [2, 0, 0], [4, 0, 0]]
  reference: 3

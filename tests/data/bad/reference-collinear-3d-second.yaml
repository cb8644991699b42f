# expect-key: uavs.reference
# expect-text: UAV 2's target and UAV 1's lie on one line through the origin
# With UAV 2 numbered 1, the first listed UAV becomes UAV 2: its target on the new UAV 1's line.
dimension: 3
uavs:
  start: [[2, 0, 1], [2, 2, 1], [4, 1, 1]]
  target: [[3, 0, 0], [6, 0, 0], [4, 3, 0]]
  reference: 2

# expect-key: uavs.target[2]
# expect-text: UAV 3's target position
# With UAV 3 numbered 1 the frame's +x points at its start (0, 4): its target (8, 0) in that
# frame lies at (0, 8) in the world, inside the box (the message numbers the UAVs as listed).
# Without uavs.reference the same target lies at (8, 0), clear of it.
uavs:
  start: [[2, 0], [3, 2], [0, 4]]
  target: [[6, 0], [6, 3], [8, 0]]
  reference: 3
obstacles:
  - {min: [-1, 7.5], max: [1, 8.5]}

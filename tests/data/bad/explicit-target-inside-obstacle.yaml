# expect-key: uavs.target[1]
# expect-text: inside obstacle 2
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
  target: [[10, 0], [0, 10], [-10, 0]]
obstacles:
  - {min: [20, 20], max: [30, 30]}
  - {min: [-1, 9], max: [1, 11]}

# expect-key: uavs.target.count
# expect-text: must equal the number of UAVs
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
  target: {shape: circle, radius: 45, count: 9}

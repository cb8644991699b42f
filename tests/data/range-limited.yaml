# A range-limited swarm with one UAV beyond everybody's 15 m sensing range (UAV 6).
version: 1
name: range-limited
uavs:
  start: [[10, 0], [0, 10], [10, 10], [-10, 5], [5, -10], [60, 60]]
  target: {shape: circle, radius: 20}
sensing:
  model: ranging
  max_range_m: 15

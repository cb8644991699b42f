# expect-key: sensing.max_range_m
# expect-text: 20000 UAVs with an unlimited sensing range measure all 2e+08 pairs
uavs:
  start: {shape: grid, spacing: 1, count: 20000}

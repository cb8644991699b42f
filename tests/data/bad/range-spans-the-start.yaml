# expect-key: sensing.max_range_m
# expect-text: a sensing range of 1e+06 m, which spans the whole start,
uavs:
  start: {shape: grid, spacing: 1, count: 20000}
sensing: {max_range_m: 1e6}

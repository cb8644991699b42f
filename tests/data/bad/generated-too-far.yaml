# expect-key: uavs.start[0]
# expect-text: (from the circle generator of uavs.start) is too far out; expected coordinates within ±1e+09 m
uavs:
  start: {shape: circle, radius: 1e308, count: 3}

# expect-key: user[0]
# expect-text: within ±1e+09 m, got 1e308
user: [1e308, 0]
uavs:
  start: {shape: circle, radius: 1e308, count: 3}

# expect-key:
# expect-text: YAML syntax error
uavs:
  start: [[2, 0], [2, -2], [2, 2]
sensing: {model: ranging}

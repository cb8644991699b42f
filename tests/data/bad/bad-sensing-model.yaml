# expect-key: sensing.model
# expect-text: ranging|bearing|hybrid
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing: {model: radar}

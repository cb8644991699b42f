# expect-key: sensing.bearing.sigma_deg
# expect-text: greater than 0
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  bearing: {sigma_deg: 0}

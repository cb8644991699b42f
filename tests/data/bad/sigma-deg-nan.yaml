# expect-key: sensing.bearing.sigma_deg
# expect-text: finite
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  bearing: {sigma_deg: .nan}

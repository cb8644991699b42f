# expect-key: sensing.ranging.nlos_sigma_m
# expect-text: greater than 0 at every distance
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, sigma_m: 0.1, nlos_sigma_m: 0}

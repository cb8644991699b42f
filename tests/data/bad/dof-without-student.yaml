# expect-key: sensing.ranging.dof
# expect-text: noise is not student_t
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {law: additive, sigma_m: 0.1, dof: 3}

# expect-key: sensing.ranging.dof
# expect-text: degrees of freedom
uavs:
  start: [[2, 0], [2, -2], [2, 2]]
sensing:
  ranging: {noise: student_t, dof: 0}

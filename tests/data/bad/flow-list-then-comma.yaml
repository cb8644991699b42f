# expect-key:
# expect-text: unexpected `,`
[[2, 0], [2, -2], [2, 2]], x

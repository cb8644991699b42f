# expect-key:
# expect-text: YAML syntax error at line 3, column 1: unexpected `,`
,

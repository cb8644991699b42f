# expect-key:
# expect-text: top level
just some text

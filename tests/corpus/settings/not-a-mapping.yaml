# expect: expected a mapping
- a
- b

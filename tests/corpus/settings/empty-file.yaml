# expect: expected a mapping

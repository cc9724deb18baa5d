# expect: not valid YAML


$schema: "https://json-schema.org/draft/2020-12/schema"
description: pinstt workflow settings (config/config.yaml)
type: object
properties:
  cases:
    type: array
    items: {type: string, pattern: "^[A-Za-z0-9_.-]+$"}
  train_args:
    # only flags that leave the workflow's paths alone (pinstt/pipeline/workflow_args.py checks each)
    type: string
    pattern: "^[A-Za-z0-9 =_-]*$"
  sweep: {type: string}
required: [cases]
additionalProperties: false

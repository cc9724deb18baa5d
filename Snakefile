# pinstt workflow: spec -> collocation -> tube -> certificate -> verified.onnx -> simulations.
# Every rule calls the `pinstt` CLI (which also runs by hand); all logic lives in the package.

from snakemake.utils import min_version, validate

min_version("8.0")

configfile: "config/config.yaml"
validate(config, schema="workflow/schemas/config.schema.yaml")

include: "workflow/rules/common.smk"
include: "workflow/rules/tube.smk"
include: "workflow/rules/sim.smk"


rule all:
    input:
        all_targets(),
    default_target: True

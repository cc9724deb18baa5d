# pinstt workflow: spec -> collocation -> tube -> certificate -> verified.onnx -> simulations.
# Every rule calls the `pinstt` CLI (which also runs by hand); all logic lives in the package.

import os
import sys
from pathlib import Path

from snakemake.utils import min_version, validate

min_version("8.0")

# The rules call `pinstt`: take the one installed beside the Python that runs Snakemake, also in
# a cluster job, whose shell need not have the submitting shell's PATH (or an activated venv).
os.environ["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])

configfile: "config/config.yaml"
validate(config, schema="workflow/schemas/config.schema.yaml")

include: "workflow/rules/common.smk"
include: "workflow/rules/tube.smk"
include: "workflow/rules/sim.smk"
include: "workflow/rules/sweep.smk"


rule all:
    input:
        all_targets(),
    default_target: True

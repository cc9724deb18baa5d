# The workflow's test configuration (CI: tests/test_workflow.py runs
# `snakemake --directory .test --cores 2`): one small case that exercises every rule
# (plan, sample, train, verify, export, simulate, plot) in a few seconds.
cases:
  - reach
train_args: "--quiet"

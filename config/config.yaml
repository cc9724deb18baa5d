# Workflow settings (Snakemake). Case settings live in specs/<case>.yaml beside specs/<case>.stl.
# `snakemake --cores 2` builds every case listed here; any other case with a spec and a
# settings file can be built by naming its target, e.g. artifacts/mytask/verified.onnx.
cases:
  - quadrotor
  - stlcg-1
  - stlcg-2
  - stlfrag-1
  - stlfrag-2
  - omnibot
  - formation
  - franka
# extra arguments for `pinstt train` (e.g. "--quiet": without it the log gets a plain progress
# line every few seconds and one at the end)
train_args: ""
# the sweep built by `snakemake sweep` (workflow/rules/sweep.smk)
sweep: config/sweep.yaml

# Snakemake profile for a SLURM cluster: `snakemake --profile profiles/slurm <targets>`.
# Each rule's job is submitted with sbatch by snakemake-executor-plugin-slurm
# (`pip install -e '.[cluster]'`); the rules' threads and resources (mem_mb, runtime in min)
# become --cpus-per-task, --mem and --time. For a real site, set the partition and account
# below (or per rule with set-resources) and run from a folder on the cluster's shared
# filesystem: jobs read and write artifacts/ there; nothing goes through /tmp.
executor: slurm
jobs: 50                        # jobs queued or running at once
latency-wait: 30                # s to wait for outputs to appear on a shared filesystem
retries: 0                      # a failed stage is a result (exit 3 infeasible, 4 not certified), not a glitch
printshellcmds: true
rerun-incomplete: true
# the executor's first status check (default 40 s) after a submission; later checks back off
slurm-init-seconds-before-status-checks: 2
# without slurm_account the executor guesses one with sacct and otherwise submits without -A
default-resources:
  mem_mb: 1000
  runtime: 30
  # slurm_partition: "compute"  # a real site: its partition (`sinfo -s` lists them)
  # slurm_account: "myproject"  # a real site: the account to charge (`sacctmgr show assoc user=$USER`)
# set-resources:                # per-rule overrides, e.g. a longer or bigger training job
#   train:
#     runtime: 120
#     mem_mb: 4000

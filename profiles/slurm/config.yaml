# Snakemake profile for a SLURM cluster: `snakemake --profile profiles/slurm <targets>`.
# Each case's chain of stages is submitted as one sbatch job by snakemake-executor-plugin-slurm
# (`pip install -e '.[cluster]'`); the rules' threads and resources (mem_mb, runtime in min),
# laid out for the group (memory: its largest stage; runtime: the sum), become
# --cpus-per-task, --mem and --time. For a real site, set the partition and account
# below (or per rule with set-resources) and run from a folder on the cluster's shared
# filesystem: jobs read and write artifacts/ there; nothing goes through /tmp.
executor: slurm
jobs: 50                        # jobs queued or running at once
latency-wait: 30                # s to wait for outputs to appear on a shared filesystem
retries: 0                      # a failed stage is a result (exit 3 infeasible, 4 not certified), not a glitch
printshellcmds: true
rerun-incomplete: true
show-failed-logs: true          # a failed stage's own message (its log) in this run's output
# One sbatch job per case (or sweep variant): its whole chain, sample -> plan -> train ->
# verify -> export -> simulate -> plot, is one group, so the cluster schedules and the executor
# polls one job instead of one per stage (each stage still runs as its own job step inside it,
# with its own log and benchmark file). Rules outside the group (sweep_case, sweep_report) are
# local rules. Without this profile (`--cores 2`) groups are not used.
groups:
  - sample=chain
  - plan=chain
  - train=chain
  - verify=chain
  - export=chain
  - simulate=chain
  - plot=chain
# how many chains (connected components) one job may hold: 1, one job per case or variant, all
# submitted at once, is the most parallel; `--group-components chain=4` packs 4 variants of a
# sweep into each job (fewer, longer jobs: for a site that limits or slowly schedules jobs)
group-components:
  - chain=1
# The executor runs a group's stages one after another (the job's Snakemake has `--jobs 1`), so a
# group job needs the CPUs of its widest stage, not of stages that could run side by side
# (sample and plan, the Monte Carlo batches): `cores` is the width each group's resources are
# laid out in (and the most threads a rule gets). Every stage here is single-threaded; raise it
# together with a rule's threads.
cores: 1
# The executor's first status check after a submission (default 40 s); after a check that finds
# a job finished the next one comes this soon again, otherwise 10 s later each time (the
# plugin's backoff, up to 180 s). Status by sacct; a site without accounting: squeue (below).
slurm-init-seconds-before-status-checks: 2
# slurm-status-command: squeue  # a site without accounting (needs MinJobAge above the waits)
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

# A sweep (`snakemake --cores 2 sweep`, or through SLURM: `snakemake --profile profiles/slurm
# sweep`): every case x seed x (L_c, L_r) pair is a variant, derived from specs/<case>.yaml into
# artifacts/sweep/<case>-s<seed>-Lc<L_c>-Lr<L_r>/ and built by the ordinary stage rules; its
# Monte Carlo campaign is split into `batches` simulation jobs of `rollouts` rollouts each
# (scenario copies mc-0, mc-1, ... of the named scenario, seeds seed, seed + 1, ...).
# The table: artifacts/sweep/results.tsv (also printed by `pinstt sweep-report`).
cases: [quadrotor, stlfrag-2]
seeds: [0, 1]
lipschitz:            # (L_c, L_r) pairs
  - [1.0, 0.5]
  - [0.9, 0.4]
monte_carlo:
  scenario: {quadrotor: random, stlfrag-2: disturbed}
  batches: 2
  rollouts: 20

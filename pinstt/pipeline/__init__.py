"""What a stage runs around its work: the whole-case preflight, sweeps, the workflow arguments."""

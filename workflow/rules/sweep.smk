# Sweeps: `snakemake --cores 2 sweep` builds every variant of config/sweep.yaml (or the file
# given by `--config sweep=...`) through the ordinary stage rules, as case sweep/<variant>, and
# writes one results table. Variants and the table are made by the pinstt CLI
# (pinstt derive, pinstt sweep-report); the logic is in pinstt/pipeline/sweep.py.

import functools

from pinstt.pipeline.sweep import SWEEP_ROOT, load_sweep, overrides


@functools.cache
def sweep_config():
    """The sweep file named by config['sweep'], validated (read only when a sweep is built)."""
    return load_sweep(config.get("sweep", "config/sweep.yaml"))


def sweep_variant(name):
    """The variant called ``name`` in the sweep file."""
    return sweep_config().variant(name)


def sweep_base_settings(wildcards):
    """The base case's settings file a variant is derived from."""
    return f"specs/{sweep_variant(wildcards.variant).base}.yaml"


def sweep_assignments(wildcards):
    """The variant's `pinstt derive --set` arguments, as a list the rule quotes one by one
    (a param: a changed sweep reruns only the variants whose settings it changes)."""
    variant = sweep_variant(wildcards.variant)
    scenarios = case_settings(variant.base).get("scenarios") or {"nominal": {}}
    sets = overrides(sweep_config(), variant, scenarios)
    return [arg for s in sets for arg in ("--set", s)]


def sweep_targets(wildcards=None):
    """Every variant's certificate and Monte Carlo batch summaries (the report's inputs)."""
    sweep = sweep_config()
    out = []
    for variant in sweep.variants:
        out.append(f"{SWEEP_ROOT}/{variant.name}/certificate.json")
        out += [f"{SWEEP_ROOT}/{variant.name}/sim/{b}.json" for b in sweep.batch_names()]
    return out


rule sweep_case:
    input:
        settings=sweep_base_settings,
    output:
        settings=f"{SWEEP_ROOT}/{{variant}}/{{variant}}.yaml",
        spec=f"{SWEEP_ROOT}/{{variant}}/{{variant}}.stl",
    params:
        sets=sweep_assignments,
    log:
        f"{SWEEP_ROOT}/{{variant}}/logs/derive.log",
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    wildcard_constraints:
        variant="[A-Za-z0-9_.-]+",
    localrule: True  # a second of work: on a cluster, run it where snakemake runs
    shell:
        "pinstt derive --case {input.settings:q} {params.sets:q} -o {output.settings:q} 2>&1 | tee {log:q}"


rule sweep_report:
    input:
        sweep=config.get("sweep", "config/sweep.yaml"),
        results=sweep_targets,
    output:
        table=f"{SWEEP_ROOT}/results.tsv",
    localrule: True
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    shell:
        "pinstt sweep-report --sweep {input.sweep:q} -o {output.table:q}"


rule sweep:
    input:
        f"{SWEEP_ROOT}/results.tsv",
    localrule: True

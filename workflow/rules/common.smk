# Helpers shared by the rules: the case list, scenario names, format versions.

import copy
import functools

import yaml
from pathlib import Path

from pinstt.files.artifacts import FORMAT_VERSIONS
from pinstt.pipeline.workflow_args import train_arguments
from pinstt.plan import uses as plan_uses


def settings_path(case):
    """A case's settings file: specs/<case>.yaml, or for a sweep variant (case sweep/<name>) the
    file derived for it, artifacts/sweep/<name>/<name>.yaml (rule sweep_case)."""
    if case.startswith("sweep/"):
        name = case.split("/", 1)[1]
        return Path("artifacts") / case / f"{name}.yaml"
    return Path("specs") / f"{case}.yaml"


def settings_file(wildcards):
    """The settings file the stages of a case read (an input of every stage's rule)."""
    return str(settings_path(wildcards.case))


def case_settings(case):
    """The case's settings as a dict; {} if missing or unreadable.

    Only the DAG is built from this; a broken file is left for the stages to report
    (`pinstt sample` names its line and column), instead of failing here with a traceback. A
    sweep variant not derived yet is read as its base case (the sweep changes no plan setting)."""
    path = settings_path(case)
    if case.startswith("sweep/") and not path.exists():
        path = Path("specs") / f"{sweep_variant(case.split('/', 1)[1]).base}.yaml"
    try:
        stat = path.stat()
    except OSError:
        return {}
    return copy.deepcopy(_read_settings(str(path), stat.st_ino, stat.st_mtime_ns,
                                        stat.st_ctime_ns, stat.st_size))


# libyaml's loader where PyYAML has it (the pure-Python one took a tenth of a second of every
# `snakemake` start: the DAG reads each case's settings a few times)
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


@functools.lru_cache(maxsize=256)
def _read_settings(path, inode, mtime_ns, ctime_ns, size):
    """A settings file's mapping, read once per version of the file ({} if unreadable)."""
    try:
        data = yaml.load(Path(path).read_text(), Loader=_YAML_LOADER)
    except (OSError, yaml.YAMLError):
        return {}
    return data if isinstance(data, dict) else {}


def spec_file(wildcards):
    """The .stl a case's settings name (``spec:``, relative to specs/), else specs/<case>.stl;
    a sweep variant's is the copy beside its settings.

    The stages read this file, so it is the rules' input: editing it reruns the chain."""
    if wildcards.case.startswith("sweep/"):
        return str(settings_path(wildcards.case).with_suffix(".stl"))
    name = case_settings(wildcards.case).get("spec")
    name = name if isinstance(name, str) and name else f"{wildcards.case}.stl"
    return str(Path("specs") / name)


def uses_plan(case):
    """Whether the case's training warm-starts from the planner: training.warm_start: plan, or
    (the default) no warm start stated on a point-mass model, when the planner finds a plan."""
    return plan_uses.uses_plan(case_settings(case))


def plan_stated(case):
    """training.warm_start: plan in the case settings (no plan found is then an error)."""
    return plan_uses.plan_stated(case_settings(case))


def plan_by_default(case):
    """No warm start stated and a point-mass model: plan with --optional (no plan: cold start)."""
    return plan_uses.plan_by_default(case_settings(case))


def plan_optional(wildcards):
    """``--optional`` for pinstt plan when the plan is only the default warm start (a list:
    the rules quote each argument, ``{params.optional:q}``)."""
    return ["--optional"] if plan_by_default(wildcards.case) else []


def plan_input(wildcards):
    """train's extra input: the case's plan.npz when its warm start is the plan, else none."""
    return {"plan": f"artifacts/{wildcards.case}/plan.npz"} if uses_plan(wildcards.case) else {}


def plan_argument(wildcards, input):
    """``--plan <plan.npz>`` for pinstt train when the case uses the plan (a list, quoted
    per argument)."""
    return ["--plan", str(input.plan)] if "plan" in input.keys() else []


def scenarios(case):
    """Scenario names of a case (nominal when the file names none)."""
    listed = case_settings(case).get("scenarios")
    return list(listed) if isinstance(listed, dict) and listed else ["nominal"]


def all_targets():
    """verified.onnx, every scenario's log and its figures, for every configured case."""
    out = []
    for case in config["cases"]:
        out.append(f"artifacts/{case}/verified.onnx")
        for scenario in scenarios(case):
            out.append(f"artifacts/{case}/sim/{scenario}.mcap")
            out.append(f"artifacts/{case}/figures/{scenario}")
    return out


wildcard_constraints:
    # a case of specs/, or a sweep variant sweep/<name> (workflow/rules/sweep.smk)
    case="(sweep/)?[A-Za-z0-9_.-]+",
    scenario="[A-Za-z0-9_.-]+",

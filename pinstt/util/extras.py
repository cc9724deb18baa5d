"""Which optional install (``pip install 'pinstt[EXTRA]'``) brings each optional package.

The core install checks specs, computes robustness, inspects artifacts, verifies, exports and
evaluates a verified tube with the controller; training, plotting, planning, the workflow, the
baselines and the arm need an extra. A stage that imports a package of a missing extra fails
with :class:`MissingExtraError`, which names the extra to install.
"""

from __future__ import annotations

from pinstt.errors import MissingExtraError

#: top-level module -> the extra of pyproject.toml that installs it
EXTRA_OF: dict[str, str] = {
    "torch": "train",
    "matplotlib": "plot",
    "highspy": "plan",
    "snakemake": "workflow",
    "scipy": "baselines",
    "osqp": "baselines",
    "z3": "baselines",
    "pinocchio": "arm",
    "example_robot_data": "arm",
}


def missing_extra(exc: ModuleNotFoundError) -> MissingExtraError | None:
    """The error to report for ``exc``, or None when the missing module belongs to no extra (a
    broken install: let it propagate)."""
    module = (exc.name or "").split(".")[0]
    extra = EXTRA_OF.get(module)
    if extra is None:
        return None
    return MissingExtraError(f"needs {module}, which is not installed; install it with "
                             f"pip install 'pinstt[{extra}]' (or 'pinstt[all]' for everything)")

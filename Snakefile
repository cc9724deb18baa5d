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


# Snakemake's scheduler starts a threading.Timer after each scheduling round (its job rate
# limit, --max-jobs-per-timespan, default 100/1s) and never cancels it; the timer is not a
# daemon, so Python waits up to a second for it after the last job. Cancelling the pending
# timers once the run is over (they only wake a scheduler that has finished) ends the process
# at once: measured about 1 s off every `snakemake` run. Only the scheduler's own timers (its
# _schedule_reevalutation, sic) are touched, so a host program's are left alone.
def cancel_pending_timers(log):
    import threading

    for thread in threading.enumerate():
        function = getattr(thread, "function", None)
        if isinstance(thread, threading.Timer) and "_schedule_reevalutation" in getattr(
                function, "__qualname__", ""):
            thread.cancel()


onsuccess:
    cancel_pending_timers(log)


onerror:
    cancel_pending_timers(log)

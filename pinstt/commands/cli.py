"""The `pinstt` command: one sub-command per stage; errors become messages and exit codes.

Exit codes: 0 success, 1 internal error, 2 bad input (spec, config, artifact, trajectory) or an
output that cannot be written (read-only folder, disk full),
3 task proven infeasible (the reachability bound; never said without a proof), 4 certificate
failed, 5 a simulated run broke a proven guarantee, 6 no plan found (time limit, or an infeasible
encoding: no proof), 7 no tube found (training ended with a loss term positive: no proof),
130 interrupted (SIGINT, Ctrl-C), 143 terminated
(SIGTERM, e.g. a cancelled Snakemake or cluster job). An interrupted or terminated stage
leaves either its previous outputs or its complete new ones, never a mix and no temporary file:
a stage's outputs land together (pinstt.files.outputs.OutputSet), and the message says which.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from collections.abc import Sequence
from types import FrameType

from pinstt import __version__
from pinstt.errors import PinsttError
from pinstt.util.suggest import did_you_mean

#: sub-command -> module in pinstt.commands (imported only when that command runs).
COMMANDS = {
    "check": "check",
    "design": "design",
    "robustness": "robustness",
    "plan": "plan",
    "sample": "sample",
    "train": "train",
    "verify": "verify",
    "export": "export",
    "simulate": "simulate",
    "plot": "plot",
    "inspect": "inspect",
    "derive": "derive",
    "sweep-report": "sweep_report",
    "completion": "completion",
}

_HELP = {
    "check": "parse and check .stl files; print a summary",
    "design": "what the tracking proof will ask of the tube, from the limits alone (no training)",
    "robustness": "robustness of a sampled trajectory (CSV or NPZ) against a spec",
    "plan": "a trajectory satisfying the spec within the limits (MILP) -> plan.npz",
    "sample": "collocation points for a case -> collocation.npz",
    "train": "train the physics-informed tube network -> tube.npz",
    "verify": "prove the tube over continuous time -> certificate.json",
    "export": "write verified.onnx and/or the C controller for a certified tube",
    "simulate": "closed loop through verified.onnx -> sim/<scenario>.mcap + .json",
    "plot": "figures (PNG) from a simulation MCAP log",
    "inspect": "print an artifact's metadata and its chain back to the spec",
    "derive": "a case with settings overridden -> its settings file and spec copy",
    "sweep-report": "the results table of a sweep (config/sweep.yaml) -> TSV, printed",
    "completion": "print a shell completion script (bash or zsh) for pinstt",
}


def version_text() -> str:
    """``pinstt X.Y.Z`` and the format version of each artifact kind this pinstt reads."""
    from pinstt.files.artifacts import FORMAT_VERSIONS

    formats = ", ".join(f"{kind} {version}" for kind, version in FORMAT_VERSIONS.items())
    return f"pinstt {__version__}\nartifact formats: {formats}"


#: the top-level help's closing text: a first session and what the exit codes mean
EPILOG = """\
examples:
  pinstt check specs/door.stl                      parse and check a task
  pinstt design --case specs/door.yaml             what the tracking proof asks, before training
  snakemake --cores 2 artifacts/door/verified.onnx build and certify it (the workflow)
  pinstt inspect artifacts/door/verified.onnx      what a tube was made from, and its certificate
  pinstt COMMAND --help                            the arguments of one command
  pinstt completion bash > ~/.local/share/bash-completion/completions/pinstt
                                                   tab completion (bash or zsh)

exit codes:
  0    ok
  2    bad input (spec, settings, artifact, trajectory), an output that cannot be written,
       or a missing optional package (the message names the extra to install)
  3    task proven infeasible within the declared limits (the reachability bound)
  4    certificate failed (verify, export, design)
  5    a simulated run broke a proven guarantee
  6    no plan found (time limit or infeasible encoding: no proof)
  7    no tube found (training ended with a loss term positive: no proof)
  130  interrupted (Ctrl-C); 143 terminated (SIGTERM)

documentation: README.md and docs/ (docs/tutorial.md to start)"""


def build_parser(full: bool = False) -> argparse.ArgumentParser:
    """The argument parser, with each sub-command's arguments loaded lazily on demand, or with
    ``full``, every sub-command's arguments at once (shell completion: imports each command;
    one whose optional packages are missing is listed without its arguments)."""
    parser = argparse.ArgumentParser(
        prog="pinstt", formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
        description="Compile STL task specifications into verified spatiotemporal tubes and\n"
                    "drive robots through them with an input-bounded controller.")
    parser.add_argument("--version", action="version", version=version_text(),
                        help="print the version and the artifact formats it reads, then exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        if not full:
            sub.add_parser(name, help=_HELP[name], add_help=False)
            continue
        command = sub.add_parser(name, help=_HELP[name], description=_HELP[name])
        try:
            importlib.import_module(f"pinstt.commands.{COMMANDS[name]}").add_arguments(command)
        except ModuleNotFoundError:  # an extra that is not installed
            pass
    return parser


def _command_parser(name: str):  # noqa: ANN202 - returns (parser, module)
    from pinstt.util.imports import import_held

    # held: a Ctrl-C inside a native module's initialisation (onnx, torch) would otherwise
    # surface as "ImportError: initialization failed"; it arrives right after instead
    module = import_held(f"pinstt.commands.{COMMANDS[name]}")
    parser = argparse.ArgumentParser(prog=f"pinstt {name}", description=_HELP[name])
    module.add_arguments(parser)
    return parser, module


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM so that atomic writes clean up as on Ctrl-C."""


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise Terminated(signum)


def _install_signal_handlers() -> None:
    """SIGTERM unwinds like KeyboardInterrupt (temporary files are removed on the way out)."""
    try:
        signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (e.g. main() called from a worker thread)
        pass


def _what_was_written() -> str:
    """What an interrupted stage leaves: nothing new, or its complete new outputs."""
    from pinstt.files.outputs import LANDED

    if not LANDED:
        return "no artifact was written (any earlier outputs are as they were)"
    return ("its outputs had already been written, complete: "
            + ", ".join(str(p) for p in LANDED))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `pinstt` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:  # no command: the usage on stderr, as for any other missing argument
        build_parser().print_usage(sys.stderr)
        print("pinstt: error: a command is required (pinstt --help lists them)", file=sys.stderr)
        return 2
    if argv[0] not in COMMANDS and not argv[0].startswith("-"):
        print(f"pinstt: unknown command {argv[0]!r}{did_you_mean(argv[0], COMMANDS)}\n"
              f"commands: {', '.join(COMMANDS)} (pinstt --help)", file=sys.stderr)
        return 2
    if argv[0] not in COMMANDS:
        build_parser().parse_args(argv)
        return 2
    # Line-buffer stdout even into a pipe (`pinstt ... 2>&1 | tee log` in the workflow), so
    # results and error messages reach the log in the order they were printed.
    if hasattr(sys.stdout, "reconfigure"):
        sys.stdout.reconfigure(line_buffering=True)
    from pinstt.files.outputs import LANDED

    LANDED.clear()
    previous = signal.getsignal(signal.SIGTERM)
    _install_signal_handlers()
    try:
        parser, module = _command_parser(argv[0])
        args = parser.parse_args(argv[1:])
        from pinstt.files.inputs import reading

        with reading():  # every input hashed as read: provenance is of the bytes consumed
            return int(module.run(args) or 0)
    except PinsttError as exc:
        print(f"pinstt {argv[0]}: {exc}", file=sys.stderr)
        return exc.exit_code
    except ModuleNotFoundError as exc:  # an optional package of an extra that is not installed
        from pinstt.util.extras import missing_extra

        error = missing_extra(exc)
        if error is None:
            raise
        print(f"pinstt {argv[0]}: {error}", file=sys.stderr)
        return error.exit_code
    except BrokenPipeError:  # output piped into `head` and closed early
        sys.stderr.close()
        return 0
    except OSError as exc:  # a log or summary that could not be written: disk full, read-only
        from pinstt.files.outputs import WRITE_ERRNOS, output_error

        if exc.errno not in WRITE_ERRNOS:
            raise
        error = output_error(exc.filename or "output", exc)
        print(f"pinstt {argv[0]}: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        print(f"pinstt {argv[0]}: interrupted; {_what_was_written()}", file=sys.stderr)
        return 130
    except Terminated:
        print(f"pinstt {argv[0]}: terminated; {_what_was_written()}", file=sys.stderr)
        return 143
    finally:
        try:
            signal.signal(signal.SIGTERM, previous)
        except (ValueError, TypeError):  # not the main thread, or a handler set outside Python
            pass


def console() -> None:
    """The installed `pinstt` script: :func:`main`, then the process ends.

    A stage that loaded torch (train) ends with ``os._exit`` once its output is flushed: its
    artifacts are written and closed by then (atomically, inside the command), and torch's own
    interpreter teardown is a sizeable part of a short training (docs/benchmarks.md), on the
    workflow's critical path. Every other stage exits normally; most tests call :func:`main`."""
    code = main()
    if "torch" in sys.modules:
        import logging
        import os

        logging.shutdown()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (BrokenPipeError, ValueError):  # the reader left (`| head`), or closed
                pass
            except OSError:  # the last output could not be written (a full disk)
                code = code or 120  # what Python's own exit reports then
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    console()

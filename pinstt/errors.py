"""One exception tree; the CLI maps each class to one exit code."""

from __future__ import annotations


class PinsttError(Exception):
    """Base of every error pinstt reports to a user (never shown as a traceback)."""

    exit_code = 1


class SpecError(PinsttError, ValueError):
    """A malformed or inconsistent `.stl` specification (syntax or static check)."""

    exit_code = 2

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 column: int | None = None, context: str | None = None) -> None:
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.context = context
        super().__init__(self.render())

    def render(self) -> str:
        """`file:line:col: message`, then the offending line with a caret."""
        where = self.file or "<spec>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        text = f"{where}: error: {self.message}"
        if self.context:
            text += "\n" + self.context.rstrip("\n")
        return text


class ConfigError(PinsttError, ValueError):
    """Invalid case settings (a YAML key missing, of the wrong type or out of range)."""

    exit_code = 2


class MissingExtraError(PinsttError):
    """An optional package a stage needs is not installed (the message names the extra)."""

    exit_code = 2


class ArtifactError(PinsttError):
    """An artifact that is missing, corrupt, of an unknown format version or mismatched."""

    exit_code = 2


class OutputError(PinsttError):
    """An output that cannot be written (read-only or missing folder, disk full, no permission)."""

    exit_code = 2


class TrajectoryError(PinsttError, ValueError):
    """A trajectory that cannot be evaluated (too short, wrong columns, bad time grid)."""

    exit_code = 2


class InfeasibleError(PinsttError):
    """The task is *proven* infeasible within the declared limits; the message names the proof
    (the reachability bound, pinstt.certify.reach). Never raised without one."""

    exit_code = 3


class NoTubeFoundError(PinsttError):
    """Training ended with a loss term still positive: no tube was found, which proves nothing
    about the task (the message lists each term, its target and the settings to change)."""

    exit_code = 7


class PlanNotFoundError(PinsttError):
    """The planner found no plan within its time limit (no proof of anything)."""

    exit_code = 6


class CertificateError(PinsttError):
    """A check of the continuous-time certificate failed; no verified tube is produced."""

    exit_code = 4


class GuaranteeViolation(PinsttError):
    """A closed loop inside the certified model class broke a proven guarantee (a pinstt bug, or
    a plant outside its declared model); the log and summary are kept for inspection."""

    exit_code = 5

"""Re-run the shell sessions quoted in README.md and docs/ and write their real output back.

``python tests/refresh_doc_sessions.py`` runs every quoted ``$ command`` exactly as
tests/test_docs_sessions.py does (one scratch copy, same order) and replaces the shown output of
each command whose output no longer fits it. Where the shown output abbreviates with ``...``,
each run of shown lines between the ``...`` is replaced by the printed lines from the one that
matches its first line (exactly, else the closest) to the one that matches its last; a run that
cannot be placed so is left, its diff printed, and the script exits 1."""

from __future__ import annotations

import difflib
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _doc_blocks import ELLIPSIS, Session, matches, normalise  # noqa: E402
from test_docs_sessions import COPIED, DOCS, ROOT, _all_sessions, _run  # noqa: E402


def _find(line: str, printed: list[str], start: int) -> int | None:
    """Index in ``printed`` (from ``start``) of the line that fits ``line``: the first equal one
    after normalising, else the closest one (ratio over 0.75), else None."""
    want = normalise(line)
    got = [normalise(p) for p in printed[start:]]
    if want in got:
        return start + got.index(want)
    ratios = [difflib.SequenceMatcher(None, want, g).ratio() for g in got]
    if ratios and max(ratios) > 0.75:
        return start + ratios.index(max(ratios))
    return None


def _refit(shown: list[str], printed: list[str]) -> list[str] | None:
    """The shown output with each run between ``...`` lines replaced by the printed lines it
    stands for; None where a run cannot be placed."""
    runs: list[list[str]] = [[]]
    for line in shown:
        if line.strip() == ELLIPSIS:
            runs.append([])
        else:
            runs[-1].append(line)
    out: list[str] = []
    at = 0
    for i, run in enumerate(runs):
        if i:
            out.append(ELLIPSIS)
        if not run:
            continue
        first = _find(run[0], printed, at) if i else 0
        if first is None or (i == 0 and not matches([run[0]], printed[:1])):
            first = _find(run[0], printed, at)
        if first is None:
            return None
        if i == len(runs) - 1:
            last = len(printed) - 1
        else:
            last = _find(run[-1], printed, first)
            if last is None:
                return None
        out.extend(printed[first:last + 1])
        at = last + 1
    return out if matches(out, printed) else None


def _rewrite(path: Path, sessions: list[Session], outputs: dict[int, list[list[str] | None]]
             ) -> None:
    """Replace, in ``path``, the shown output of each command that has a new one."""
    lines = path.read_text().splitlines()
    for session in sorted(sessions, key=lambda s: -s.line):
        start = session.line - 1
        end = start
        while end < len(lines) and not lines[end].startswith("```"):
            end += 1
        body: list[str] = []
        for command, new in zip(session.commands, outputs[session.line]):
            body.append(f"$ {command.text}")
            body.extend(command.expected if new is None else new)
        lines[start:end] = body
    path.write_text("\n".join(lines) + "\n")


def main() -> int:
    """Run, compare, rewrite; 1 while an abbreviated output still differs."""
    left = 0
    with tempfile.TemporaryDirectory() as scratch:
        work = Path(scratch)
        for name in COPIED:
            if (ROOT / name).is_dir():
                shutil.copytree(ROOT / name, work / name)
            elif (ROOT / name).exists():
                shutil.copy(ROOT / name, work / name)
        ran: dict[tuple[str, int], tuple[int, list[str]]] = {}
        per_file: dict[Path, dict[int, list[list[str] | None]]] = {p: {} for p in DOCS}
        by_file: dict[Path, list[Session]] = {p: [] for p in DOCS}
        for session in _all_sessions():
            rc = 0
            news: list[list[str] | None] = []
            for command in session.commands:
                key = (command.text, rc)
                if key not in ran:
                    ran[key] = _run(command.text, work, rc)
                rc, output = ran[key]
                if matches(command.expected, output):
                    news.append(None)
                elif any(line.strip() == ELLIPSIS for line in command.expected):
                    refit = _refit(command.expected, output)
                    news.append(refit)
                    if refit is not None:
                        print(f"{session.where}: $ {command.text} (rewritten between its ...)")
                        continue
                    left += 1
                    print(f"{session.where}: $ {command.text} (abbreviated; edit by hand)")
                    print("\n".join(difflib.unified_diff(command.expected, output, "shown",
                                                         "printed", lineterm="")))
                else:
                    news.append(output)
                    print(f"{session.where}: $ {command.text} (rewritten)")
            per_file[session.path][session.line] = news
            by_file[session.path].append(session)
        for path, sessions in by_file.items():
            if any(n is not None for s in sessions for n in per_file[path][s.line]):
                _rewrite(path, sessions, per_file[path])
    return 1 if left else 0


if __name__ == "__main__":
    sys.exit(main())

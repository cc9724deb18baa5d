"""Progress of a long stage: a tqdm bar with ETA on a terminal, plain periodic lines otherwise.

A Snakemake log (stderr into a file or pipe) gets a plain line at the first step, then at most
one every ``every`` seconds, and one at the end; never carriage returns or ANSI codes. ``enabled=False`` (a stage's
``--quiet``) prints nothing. tqdm is imported only when a terminal shows the bar.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import Any, TextIO

#: seconds between two plain lines (not on a terminal)
EVERY = 5.0


def plural(count: int, unit: str) -> str:
    """``1 check``, ``2 checks``: ``count`` and ``unit`` in the right number."""
    return f"{count} {unit}" if count == 1 else f"{count} {unit}s"


def _is_terminal(stream: Any) -> bool:
    """Whether ``stream`` is an interactive terminal."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or file-like stream without isatty
        return False


class Progress:
    """``with Progress(total, "train", unit="epoch") as bar: bar.update(1, note)``.

    total: the count at completion, or None when unknown (no ETA then). note: a short status
    shown beside the bar (or at the end of a plain line). A stage that reaches its goal before
    ``total`` (training that converges early) calls :meth:`finish`, so the bar ends full.
    """

    def __init__(self, total: int | None, desc: str, *, unit: str = "it", enabled: bool = True,
                 stream: TextIO | None = None, every: float = EVERY) -> None:
        self.total, self.desc, self.unit, self.every = total, desc, unit, float(every)
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(enabled)
        self.n, self.note, self.first, self.printed = 0, "", True, ""
        self.start = self.last = time.perf_counter()
        self._bar: Any = None
        if self.enabled and _is_terminal(self.stream):
            from tqdm import tqdm

            # without a total, a count and the time (tqdm's default reads "0check [00:00, ?check/s]")
            fmt = None if total else f"{{desc}}: {unit}s done: {{n_fmt}} [{{elapsed}}]{{postfix}}"
            self._bar = tqdm(total=total, desc=desc, unit=unit, file=self.stream, leave=True,
                             dynamic_ncols=True, mininterval=0.2, bar_format=fmt)

    def update(self, n: int = 1, note: str | None = None) -> None:
        """Advance by ``n`` (and set the note)."""
        self.n += n
        if note is not None:
            self.note = note
        if not self.enabled:
            return
        if self._bar is not None:
            if note is not None:
                self._bar.set_postfix_str(note, refresh=False)
            self._bar.update(n)
            return
        now = time.perf_counter()
        if self.first or now - self.last >= self.every:  # the first says it has started
            self.first, self.last = False, now
            self._line(now)

    def set(self, n: int, note: str | None = None) -> None:
        """Advance to the count ``n``."""
        self.update(max(0, n - self.n), note)

    def finish(self, note: str | None = None) -> None:
        """The work is complete at the current count: the total becomes it (the bar ends full)."""
        if note is not None:
            self.note = note
        if self.total and self.n < self.total:
            self.total = self.n
            if self._bar is not None:
                self._bar.total = self.n
                self._bar.refresh()

    def line(self, now: float | None = None) -> str:
        """The plain line for the current state: count, share, elapsed, ETA, note."""
        now = time.perf_counter() if now is None else now
        elapsed = now - self.start
        if self.total:
            text = (f"{self.desc}: {self.n}/{plural(self.total, self.unit)} "
                    f"({100.0 * self.n / self.total:.0f} %)")
        else:
            text = f"{self.desc}: {plural(self.n, self.unit)}"
        text += f", {elapsed:.1f} s"
        if self.total and 0 < self.n < self.total:
            text += f", ETA {elapsed * (self.total - self.n) / self.n:.0f} s"
        return text + (f"; {self.note}" if self.note else "")

    def _line(self, now: float) -> None:
        self.printed = f"{self.n} {self.total} {self.note}"
        print(self.line(now), file=self.stream, flush=True)

    def close(self) -> None:
        """Finish: the bar stays on the terminal; a plain stream gets a last line."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.printed != f"{self.n} {self.total} {self.note}":  # not the line just printed
            self._line(time.perf_counter())
        self.enabled = False

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

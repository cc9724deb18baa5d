"""Outputs that cannot hurt, landed together: the writing side of every pinstt stage.

A stage declares all the files it writes in one :class:`OutputSet` before its work: a path that
is a device, FIFO, socket or folder, that names an input or another output of the run, or whose
folder cannot take a file or lacks room, is refused then. Every writer goes through
:func:`atomic_path` (JSON, NPZ, ONNX, PNG) or :class:`pinstt.sim.mcap_log.McapLog`: inside a
running set, the files are written beside their targets as temporary files named after the
target and this process, and renamed into place together with SIGINT/SIGTERM held, or removed
together; a later run removes a killed run's temporary files (docs/troubleshooting.md).
"""

from __future__ import annotations

import contextlib
import contextvars
import datetime as _dt
import errno
import os
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

from pinstt.errors import OutputError


def current_umask() -> int:
    """The process's file-creation mask (read without changing it for longer than a call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode a plain ``open(path, "w")`` would give a new file: ``0o666`` less the umask.

    ``tempfile.mkstemp`` creates files readable by their owner only (0600); an artifact renamed
    from such a file must get this mode instead, so it is as readable as any other output.
    """
    return 0o666 & ~current_umask()


#: errno values that mean "this output cannot be written here", reported without a traceback
WRITE_ERRNOS = {errno.ENOSPC: "no space left on the device (disk full)",
                errno.EDQUOT: "disk quota exceeded",
                errno.EROFS: "the file system is read-only",
                errno.EACCES: "permission denied",
                errno.EPERM: "operation not permitted",
                errno.EFBIG: "file too large for this file system",
                errno.ENOTDIR: "a part of the path is a file, not a folder",
                errno.EISDIR: "is a folder"}


def output_error(path: str | os.PathLike[str], exc: OSError) -> OutputError:
    """A plain message for an OSError met while writing the output ``path``."""
    reason = WRITE_ERRNOS.get(exc.errno or 0, exc.strerror or str(exc))
    return OutputError(f"{path}: cannot write the output ({reason}); nothing was written")


#: what each kind of non-regular file is called in a refusal
_NOT_REGULAR = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
                (stat.S_ISSOCK, "a socket"))
#: a temporary file of a killed run is removed once its owner is gone or it is this old (s)
STALE_SECONDS = 24 * 3600
#: free space reserved per output before a stage's work starts, unless it states its own
#: (bytes): less than any pinstt artifact or log takes, so a run that fits is never refused
MIN_FREE_BYTES = 4 * 1024


#: a test hook called at each step of writing an output: ``(event, path)`` with event one of
#: "created", "written", "rename", "renamed" (the fault-injection tests interrupt there)
FAULT_HOOK: Callable[[str, Path], None] | None = None


def write_step(event: str, path: Path) -> None:
    """Mark a step of writing an output (for :data:`FAULT_HOOK`; nothing otherwise)."""
    if FAULT_HOOK is not None:
        FAULT_HOOK(event, path)


def _temp_prefix(target: Path, pid: int | None = None) -> str:
    """Name prefix of the temporary files of ``target`` (owned by process ``pid``)."""
    return f".{target.name}.pinstt-{os.getpid() if pid is None else pid}-"


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends (their handlers run right after it), so
    that a file is never created without its name being recorded for clean-up, and a set of
    renames is never cut in half. Python runs signal handlers in the main thread only, so the
    handlers are swapped there (a signal mask would not do: any other thread, torch's or
    onnxruntime's, would take the signal). Off the main thread this holds nothing."""
    pending: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        pending.append(signum)

    previous: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(sig) is None:  # a handler set outside Python: leave it
                continue
            try:
                previous[sig] = signal.signal(sig, hold)
            except (ValueError, OSError, TypeError):  # a handler Python cannot replace
                continue
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for signum in pending:  # now as if it came just after the block
            handler = previous.get(signum)
            if callable(handler):
                handler(signum, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


def create_temp(target: Path, suffix: str = ".tmp") -> Path:
    """A new empty file beside ``target``, named after it and this process (so a later run
    can tell a dead run's leftovers from a live one's); created with signals held."""
    prefix = _temp_prefix(target)
    try:
        with signals_deferred():
            fd, name = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=target.parent)
            os.close(fd)
        write_step("created", Path(name))
    except BaseException:  # an interrupt delivered on the way out: leave no file behind
        with contextlib.suppress(OSError):
            for left in os.listdir(target.parent):
                if left.startswith(prefix) and left.endswith(suffix):
                    (target.parent / left).unlink()
        raise
    return Path(name)


def _owner_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (a permission error means it does)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temps(target: Path) -> list[Path]:
    """Remove the temporary files of ``target`` left by a killed run (SIGKILL, power loss):
    only pinstt's own pattern beside it, only when the owning process is gone or the file is
    older than :data:`STALE_SECONDS`. Returns what was removed."""
    removed = []
    folder = target.parent
    prefix = f".{target.name}.pinstt-"
    try:
        names = [n for n in os.listdir(folder) if n.startswith(prefix)]
    except OSError:
        return removed
    for name in names:
        pid_text = name[len(prefix):].split("-", 1)[0]
        if not pid_text.isdigit() or not name.endswith((".tmp", ".probe")):
            continue
        path = folder / name
        try:
            info = path.lstat()
        except OSError:
            continue
        if not stat.S_ISREG(info.st_mode):
            continue
        pid = int(pid_text)
        old = _dt.datetime.now().timestamp() - info.st_mtime > STALE_SECONDS
        if pid == os.getpid() or (_owner_alive(pid) and not old):
            continue
        with contextlib.suppress(OSError):
            path.unlink()
            removed.append(path)
    return removed


def _not_regular(path: Path) -> str | None:
    """What ``path`` is when it exists and is not a regular file (symlinks followed)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    for test, name in _NOT_REGULAR:
        if test(mode):
            return name
    return None if stat.S_ISREG(mode) else "not a regular file"


def _same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name one file: the same resolved path, or the same inode."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_writable(path: str | os.PathLike[str], need: int = 0) -> None:
    """Refuse, before any work, an output that cannot be created or must not be replaced: a
    folder, device, FIFO or socket at the path; a folder that cannot take a file; less than
    ``need`` bytes free there (reserved by a probe file, so quotas count; nothing stays)."""
    target = Path(path)
    kind = _not_regular(target)
    if kind == "a folder":
        raise OutputError(f"{target}: is a folder; give the file to write (e.g. "
                          f"{target / 'out'}{target.suffix})")
    if kind is not None:
        raise OutputError(f"{target}: is {kind}, not a regular file; pinstt replaces its "
                          "outputs, so give the path of a file to write; nothing was written")
    folder = target.parent
    while not folder.exists() and folder != folder.parent:  # the folders made later, on writing
        folder = folder.parent
    try:
        if not folder.is_dir():
            raise OSError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), str(folder))
        with signals_deferred():
            fd, probe = tempfile.mkstemp(prefix=_temp_prefix(folder / target.name),
                                         suffix=".probe", dir=folder)
            try:
                if need > 0:
                    _reserve(fd, folder, need)
            finally:
                os.close(fd)
                os.unlink(probe)
    except OSError as exc:
        raise output_error(target, exc) from None


def _reserve(fd: int, folder: Path, need: int) -> None:
    """Allocate ``need`` bytes in the open probe ``fd`` (ENOSPC when they are not there)."""
    try:
        os.posix_fallocate(fd, 0, need)
    except OSError as exc:
        if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
            raise
        if shutil.disk_usage(folder).free < need:  # a file system without fallocate
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(folder)) from None
    except AttributeError:  # no posix_fallocate on this platform
        if shutil.disk_usage(folder).free < need:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(folder)) from None


#: the output set of the stage running now (writes to its paths are staged, not renamed)
_ACTIVE: contextvars.ContextVar["OutputSet | None"] = contextvars.ContextVar(
    "pinstt_outputs", default=None)
#: outputs a run landed (complete) so far: the interrupt message names them
LANDED: list[Path] = []


class OutputSet:
    """Every file one stage run writes: checked before the work, landed together after it.

    The paths are refused now when one is a folder, device, FIFO or socket, names the same
    file as an input or as another output, or its folder cannot take a file (or lacks
    ``need`` bytes); stale temporary files of killed runs beside them are removed. Inside
    ``with outputs:`` every :func:`atomic_path` (and so every pinstt writer) to one of these
    paths writes a temporary file; a normal end of the block renames them all into place with
    SIGINT/SIGTERM held (restoring the previous files if a rename fails); an exception or
    interrupt removes them, leaving the previous files as they were. Folders the set created
    are removed again when nothing landed in them.
    """

    def __init__(self, outputs: Mapping[str, str | os.PathLike[str] | None], *,
                 inputs: Mapping[str, str | os.PathLike[str] | None] | None = None,
                 need: Mapping[str, int] | None = None) -> None:
        self.outputs = {label: Path(p) for label, p in outputs.items() if p is not None}
        given = {label: Path(p) for label, p in (inputs or {}).items() if p is not None}
        items = list(self.outputs.items())
        for i, (label, path) in enumerate(items):
            for other_label, other in items[:i]:
                if _same_file(path, other):
                    raise OutputError(
                        f"{path}: is both the {other_label} and the {label} of this run; give "
                        f"them different paths; nothing was written")
            for in_label, source in given.items():
                if _same_file(path, source):
                    raise OutputError(
                        f"{path}: is this run's {in_label} input; writing the {label} there "
                        f"would destroy it; give another output path; nothing was written")
        per_folder: dict[str, int] = {}
        for label, path in self.outputs.items():
            key = os.path.realpath(path.parent)
            size = (need or {}).get(label, MIN_FREE_BYTES)
            per_folder[key] = per_folder.get(key, 0) + max(int(size), 0)
        for path in self.outputs.values():  # the whole need is reserved once per folder
            key = os.path.realpath(path.parent)
            check_writable(path, per_folder.pop(key, 0))
            remove_stale_temps(path)
        self._staged: dict[Path, Path] = {}
        self._made: list[Path] = []
        self._token: contextvars.Token | None = None
        self.landed: list[Path] = []

    def declares(self, path: Path) -> Path | None:
        """The declared output that ``path`` names, if any."""
        for target in self.outputs.values():
            if target == path or _same_file(target, path):
                return target
        return None

    def stage(self, target: Path) -> Path:
        """A fresh temporary file for ``target`` (replacing an earlier one of this run)."""
        self._make_folders(target.parent)
        try:
            tmp = create_temp(target)
        except OSError as exc:
            raise output_error(target, exc) from None
        old = self._staged.pop(target, None)
        if old is not None:
            old.unlink(missing_ok=True)
        self._staged[target] = tmp
        return tmp

    def staged(self, path: Path) -> Path | None:
        """The written, not yet landed temporary file of the output ``path``, if any."""
        declared = self.declares(path)
        return None if declared is None else self._staged.get(declared)

    def forget(self, target: Path) -> None:
        """Drop ``target``'s temporary file (its writer failed)."""
        tmp = self._staged.pop(target, None)
        if tmp is not None:
            tmp.unlink(missing_ok=True)

    def _make_folders(self, folder: Path) -> None:
        """Create ``folder`` and its missing parents, remembering which were made."""
        missing = []
        while not folder.exists() and folder != folder.parent:
            missing.append(folder)
            folder = folder.parent
        for made in reversed(missing):
            try:
                made.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise output_error(made, exc) from None
            self._made.append(made)

    def __enter__(self) -> "OutputSet":
        """Route writes to the declared paths into temporary files."""
        self._token = _ACTIVE.set(self)
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        """Land everything on success; remove every temporary file otherwise."""
        if self._token is not None:
            _ACTIVE.reset(self._token)
            self._token = None
        if exc_type is None:
            self.commit()
            return
        self.discard()
        if isinstance(exc, OSError) and exc.errno in WRITE_ERRNOS:  # disk full mid-write
            named = exc.filename or ", ".join(str(p) for p in self.outputs.values())
            raise output_error(named, exc) from None

    def discard(self) -> None:
        """Remove this run's temporary files (also any whose creation an interrupt cut short)
        and the folders it made that stayed empty."""
        with signals_deferred():
            for target in list(self._staged):
                self.forget(target)
            for target in self.outputs.values():
                prefix = _temp_prefix(target)
                with contextlib.suppress(OSError):
                    for name in os.listdir(target.parent):
                        if name.startswith(prefix):
                            with contextlib.suppress(OSError):
                                (target.parent / name).unlink()
            for folder in reversed(self._made):
                with contextlib.suppress(OSError):
                    folder.rmdir()  # only when empty
            self._made.clear()

    def commit(self) -> None:
        """Rename every staged file onto its target, all or none (signals held meanwhile)."""
        with signals_deferred():
            done: list[tuple[Path, Path | None]] = []
            target = next(iter(self._staged), Path("output"))
            try:
                for target, tmp in list(self._staged.items()):
                    kind = _not_regular(target)
                    if kind is not None:  # put there since the run started
                        raise OutputError(f"{target}: is now {kind}, not a regular file; "
                                          "nothing was written")
                    os.chmod(tmp, file_mode())
                    backup = _keep_previous(target)
                    try:
                        write_step("rename", target)
                        os.replace(tmp, target)
                    except BaseException:
                        if backup is not None:
                            os.replace(backup, target)
                        raise
                    done.append((target, backup))
                    del self._staged[target]
                    write_step("renamed", target)
            except BaseException as exc:
                failed = target
                for target, backup in reversed(done):  # put the previous files back
                    with contextlib.suppress(OSError):
                        if backup is not None:
                            os.replace(backup, target)
                        else:
                            target.unlink()
                self.discard()
                if isinstance(exc, OSError):
                    raise output_error(failed, exc) from None
                raise
            for _target, backup in done:
                if backup is not None:
                    with contextlib.suppress(OSError):
                        backup.unlink()
            self.landed = [target for target, _ in done]
            LANDED.extend(self.landed)
            self._made.clear()


def _keep_previous(target: Path) -> Path | None:
    """A hard link to the file now at ``target`` (to restore it on a rollback), else None."""
    if not target.is_file():
        return None
    backup = Path(f"{target.parent}/{_temp_prefix(target)}previous.tmp")
    backup.unlink(missing_ok=True)
    try:
        os.link(target, backup)
    except OSError:  # no hard links here: move it aside instead
        os.replace(target, backup)
    return backup


def active_outputs() -> OutputSet | None:
    """The output set of the stage running now, if any."""
    return _ACTIVE.get()


def stage_temp(target: str | os.PathLike[str]) -> tuple[Path, bool]:
    """Where to write ``target`` now: the running stage's temporary file for it (True), or, for
    a file that is not one of its outputs (a scratch file, e.g. the C controller's compile
    check), a new temporary file beside it to rename later with :func:`land` (False)."""
    target = Path(target)
    outputs = _ACTIVE.get()
    declared = outputs.declares(target) if outputs is not None else None
    if outputs is not None and declared is not None:
        return outputs.stage(declared), True
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        return create_temp(target), False
    except OSError as exc:
        raise output_error(target, exc) from None


def land(tmp: Path, target: str | os.PathLike[str]) -> None:
    """Rename a finished temporary file onto ``target`` (signals held; mode of a normal file)."""
    with signals_deferred():
        try:
            os.chmod(tmp, file_mode())
            write_step("rename", Path(target))
            os.replace(tmp, target)
        except BaseException:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise
        LANDED.append(Path(target))
        write_step("renamed", Path(target))


def unstage(tmp: Path, target: str | os.PathLike[str], staged: bool) -> None:
    """Drop the temporary file of a write that failed."""
    outputs = _ACTIVE.get()
    if staged and outputs is not None:
        declared = outputs.declares(Path(target))
        if declared is not None:
            outputs.forget(declared)
    with contextlib.suppress(OSError):
        tmp.unlink()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    On any exception (KeyboardInterrupt included) the temporary file is removed and
    ``path`` is left untouched; a write that fails for want of space or permission is an
    :class:`OutputError`. The final file has the mode of a normally created file
    (``0o666`` less the umask), not mkstemp's 0600. Inside a running :class:`OutputSet` the
    rename waits for the set's commit, with its other outputs.
    """
    target = Path(path)
    tmp, staged = stage_temp(target)
    try:
        yield tmp
        write_step("written", target)
        if not staged:
            land(tmp, target)
    except BaseException as exc:
        unstage(tmp, target, staged)
        if isinstance(exc, OSError) and exc.errno in WRITE_ERRNOS:
            raise output_error(target, exc) from None
        raise

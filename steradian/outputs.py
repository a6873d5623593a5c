"""Output files: checked before the work, written whole or not at all.

Public API
----------
- :func:`check_writable` ``(path, option="-o", folder=False)``: create and
  remove a temporary file where ``path`` will be written, before any work;
  raise :class:`OutputError` (one line naming ``option``, the path and the
  reason: a directory in the way, a parent that is a file, no permission, a
  read-only file system, a name too long).
- :func:`atomic_path` ``(path)``: a context manager yielding a temporary path
  beside ``path``. Alone it renames the file over ``path`` when the block
  succeeds; inside :func:`output_set` the rename waits for the set.
- :func:`output_set`: a context manager in which every :func:`atomic_path`
  (so :func:`steradian.exr.write`, :func:`steradian.preview.write_png`) is
  staged; at the end all files are renamed into place together, and on any
  exception (Ctrl-C, SIGTERM, a failing writer, a rename that fails halfway:
  the files it replaced are restored) none is and every temporary file is
  removed. SIGTERM raises :class:`Terminated` (a KeyboardInterrupt)
  while the set is open, so it takes the same clean exit path as Ctrl-C.
- :func:`interrupts_raise`: that signal handling alone (the command line holds
  it from its first line): SIGTERM and SIGINT both raise, and both are
  remembered until handled, so that one that native code swallowed (Mitsuba
  runs Python plugin constructors inside its scene loader) still stops the
  command: :func:`raise_if_interrupted` re-raises it after such calls and
  before any file is renamed into place; :func:`interrupt_handled` is called by
  the code that turns an interrupt into a partial, marked result.
- :class:`OutputError`: the one-line error of a file that cannot be written.

Temporary names are ``.<stem>.<random>.tmp<suffix>`` with the stem cut to
:data:`TEMP_STEM_BYTES`, so that a legal 255-byte file name still has a legal
temporary name beside it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import tempfile
import threading
from pathlib import Path

from .errors import SteradianError

__all__ = ["OutputError", "TEMP_STEM_BYTES", "Terminated", "atomic_path", "check_writable", "interrupt_handled",
           "interrupts_raise", "output_set", "raise_if_interrupted"]

#: Bytes of the target's stem kept in a temporary name (mkstemp adds 8 characters).
TEMP_STEM_BYTES = 48
_MAX_SUFFIX = 16
_NAME_MAX = 255  # bytes per file name on Linux, macOS and Windows file systems
_local = threading.local()


class OutputError(SteradianError, OSError):
    """An output file cannot be written (also an OSError, for callers that catch those)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived while :func:`interrupts_raise` was open."""


def _reason(e: OSError) -> str:
    text = e.strerror or str(e)
    return text[:1].lower() + text[1:]


def _temp_affixes(path: Path) -> tuple[str, str]:
    stem, suffix = path.stem, path.suffix
    if len(os.fsencode(suffix)) > _MAX_SUFFIX:  # writers need the extension; a long one is no extension
        stem, suffix = path.name, ""
    while len(os.fsencode(stem)) > TEMP_STEM_BYTES:
        stem = stem[:-1]
    return f".{stem}.", f".tmp{suffix}"


def _make_temp(path: Path) -> str:
    prefix, suffix = _temp_affixes(path)
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=path.parent)
    os.close(fd)
    return tmp


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        return _NAME_MAX


def check_writable(path: str | os.PathLike, option: str = "-o", folder: bool = False) -> Path:
    """Make sure ``path`` (a file, or with ``folder=True`` a folder) can be written.

    Missing parent folders are created for the check and removed again, and a
    temporary file is created where the output will go and removed again: the
    check leaves nothing behind.
    """
    path = Path(path)
    try:  # bytes that are not UTF-8 arrive as lone surrogates, which OpenEXR's writer refuses after the work
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        raise OutputError(f"{option} {ascii(str(path))}: the name is not UTF-8 text; allowed: a UTF-8 file name"
                          ) from None
    where = path if folder else (path.parent if str(path.parent) else Path("."))
    ancestor = where
    while not os.path.lexists(ancestor) and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if os.path.lexists(ancestor) and not ancestor.is_dir():
        raise OutputError(f"{option} {path}: {ancestor} is a file, not a folder")
    too_long = [p.name for p in [path, *path.parents] if len(os.fsencode(p.name)) > _name_max(ancestor)]
    if too_long:
        raise OutputError(f"{option} {path}: the name {too_long[0][:40]}... is longer than "
                          f"{_name_max(ancestor)} bytes")
    if not folder and path.is_dir():
        raise OutputError(f"{option} {path}: is a directory; give a file name")
    # Folders made only for the probe are removed again, deepest first: a command refused later
    # must not leave empty folders behind (the writers create them when they write).
    created = [d for d in [where, *where.parents] if not os.path.lexists(d)]
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{option} {path}: cannot create the folder {where} ({_reason(e)})") from None
    try:
        probe = _make_temp(where / "probe" if folder else path)
        os.unlink(probe)
    except OSError as e:
        raise OutputError(f"{option} {path}: cannot write files in {where} ({_reason(e)})") from None
    finally:
        for d in created:
            with contextlib.suppress(OSError):
                d.rmdir()
    return path


def _publish(tmp: str, path: Path) -> None:
    # mkstemp makes the file 0600; give the result the mode a plain open() would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def _unlink(tmp: str) -> None:
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def _set_aside(path: Path) -> str | None:
    """Move an existing ``path`` to a temporary name beside it; None when there is none."""
    if not os.path.lexists(path):
        return None
    backup = _make_temp(path)
    os.replace(path, backup)
    return backup


def _roll_back(published: list[tuple[Path, str | None]], staged: dict[Path, str]) -> None:
    """Undo a partly done commit: new files out (back to staged, to be discarded), old files back."""
    for path, backup in reversed(published):
        with contextlib.suppress(OSError):
            if path not in staged and os.path.lexists(path):
                staged[path] = _make_temp(path)
                os.replace(path, staged[path])
        if backup is not None:
            with contextlib.suppress(OSError):
                os.replace(backup, path)


class _OutputSet:
    def __init__(self):
        self.staged: dict[Path, str] = {}

    def stage(self, path: Path) -> str:
        if path in self.staged:
            _unlink(self.staged.pop(path))
        tmp = _make_temp(path)
        self.staged[path] = tmp
        return tmp

    def commit(self) -> None:
        # Every target is checked before the first rename. Each file it replaces is first moved
        # aside (a rename in the same folder); if a later rename fails, the files already renamed
        # are taken back and the old ones restored, so the set lands whole or not at all.
        raise_if_interrupted()  # an interrupt that native code swallowed must not replace the user's files
        for path in self.staged:
            if path.is_dir():
                raise OutputError(f"{path}: is a directory; nothing was written")
        published: list[tuple[Path, str | None]] = []
        try:
            for path, tmp in list(self.staged.items()):
                backup = _set_aside(path)
                published.append((path, backup))
                _publish(tmp, path)
                del self.staged[path]
        except BaseException as e:  # Ctrl-C or SIGTERM mid-commit rolls back too
            _roll_back(published, self.staged)
            if isinstance(e, OSError):
                raise OutputError(f"{path}: cannot write it ({_reason(e)}); no file of the set was changed") from None
            raise
        for _, backup in published:
            if backup is not None:
                _unlink(backup)

    def discard(self) -> None:
        for tmp in self.staged.values():
            _unlink(tmp)
        self.staged.clear()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path`` (same extension: writers pick the format from it).

    Alone: renamed over ``path`` when the block succeeds. In an
    :func:`output_set`: renamed with the rest of the set. On an exception the
    temporary file is removed and ``path`` is untouched; an OSError or a
    writer's RuntimeError becomes a one-line :class:`OutputError`.
    """
    path = Path(path)
    current = getattr(_local, "set", None)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = current.stage(path) if current is not None else _make_temp(path)
    except OSError as e:
        raise OutputError(f"{path}: cannot write it ({_reason(e)})") from None
    try:
        yield tmp
        if current is None:
            raise_if_interrupted()
            _publish(tmp, path)
    except BaseException as e:
        if current is None:
            _unlink(tmp)
        if isinstance(e, (OSError, RuntimeError)) and not isinstance(e, SteradianError):
            reason = _reason(e) if isinstance(e, OSError) else " ".join(str(e).split())
            raise OutputError(f"{path}: cannot write it ({reason})") from e
        raise


#: The signal that arrived and has not been handled yet (None: none).
_pending: dict[str, int | None] = {"signal": None}


def _interrupt(signum: int) -> KeyboardInterrupt:
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _raise_interrupt(signum, frame):
    _pending["signal"] = signum
    raise _interrupt(signum)


def raise_if_interrupted() -> None:
    """Raise the interrupt that arrived and was not handled (one that native code swallowed)."""
    if _pending["signal"] is not None:
        raise _interrupt(_pending["signal"])


def interrupt_handled() -> None:
    """The interrupt was caught and turned into a partial, marked result: it is not pending any more."""
    _pending["signal"] = None


@contextlib.contextmanager
def interrupts_raise():
    """While open (in the main thread), SIGTERM raises :class:`Terminated` and SIGINT
    KeyboardInterrupt, so that ``finally`` blocks run and temporary files go; both are
    remembered until :func:`interrupt_handled` (see :func:`raise_if_interrupted`)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if signal.getsignal(signal.SIGTERM) is not _raise_interrupt:  # outermost: a fresh start
        _pending["signal"] = None
    previous = {s: signal.signal(s, _raise_interrupt) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def output_set():
    """Stage every :func:`atomic_path` inside; rename all at the end, or none."""
    if getattr(_local, "set", None) is not None:  # nested: the outer set decides
        yield
        return
    staged = _OutputSet()
    with interrupts_raise():
        _local.set = staged
        try:
            yield
            staged.commit()
        finally:
            _local.set = None
            staged.discard()


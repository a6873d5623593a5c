"""Input files must be regular, readable files: one check, one wording.

Public API
----------
- :func:`require_regular_file` ``(path, what, error) -> Path``: raise a one-line
  error naming the file and what it is instead (missing, a directory, a FIFO,
  a device, a socket, unreadable).
- :func:`read_bounded` ``(path, what, max_bytes, error) -> bytes``: the one reader
  of every file an input names (scenes and their includes, point CSVs, case
  files, luminaire files): a regular file after resolving links, at most
  ``max_bytes`` read, whatever the file claims its size to be.

Why stat before open: opening a FIFO blocks until a writer comes, and reading a
device (``/dev/zero``) never ends; ``Path.is_file()`` alone reports all of
these as "does not exist".
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import SteradianError

__all__ = ["require_regular_file", "read_bounded"]

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def require_regular_file(path: str | os.PathLike, what: str = "file",
                         error: type[SteradianError] = SteradianError) -> Path:
    """Return ``Path(path)`` if it names a regular file this process may read.

    Otherwise raise ``error`` with ``"<path>: <what> ..."`` (one line).
    """
    path = Path(path)
    try:
        st = os.stat(path)  # follows symbolic links, as open() would
    except FileNotFoundError:
        raise error(f"{path}: {what} does not exist") from None
    except NotADirectoryError:
        raise error(f"{path}: {what} does not exist (a parent in the path is a file, not a folder)") from None
    except OSError as e:
        raise error(f"{path}: {what} cannot be examined ({e.strerror or e})") from None
    if not stat.S_ISREG(st.st_mode):
        kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a regular file")
        raise error(f"{path}: {what} is {kind}, not a regular file")
    if not os.access(path, os.R_OK):
        raise error(f"{path}: {what} cannot be read (permission denied)")
    return path


def read_bounded(path: str | os.PathLike, what: str, max_bytes: int,
                 error: type[SteradianError] = SteradianError) -> bytes:
    """The bytes of ``path`` (a regular, readable file of at most ``max_bytes``), else a one-line ``error``.

    The check is made twice: by name before opening (a FIFO must not be opened: that blocks) and on
    the open descriptor (the name may have been swapped for a link to ``/dev/zero`` in between);
    ``O_NONBLOCK`` keeps even that open from blocking. At most ``max_bytes + 1`` bytes are read, so a
    file that grows while it is read cannot make the read unbounded.
    """
    path = require_regular_file(path, what, error)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as e:
        raise error(f"{path}: {what} cannot be read ({e.strerror or e})") from None
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            raise error(f"{path}: {what} changed into something other than a regular file while opened")
        try:
            data = f.read(max_bytes + 1)
        except OSError as e:
            raise error(f"{path}: {what} cannot be read ({e.strerror or e})") from None
    if len(data) > max_bytes:
        raise error(f"{path}: {what} is too large (over {max_bytes} bytes); allowed: at most {max_bytes} bytes")
    return data

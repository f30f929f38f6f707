"""Files in and out, safely: inputs are regular files read with a size bound; outputs are written
atomically (a temporary file beside the real target, fsync, then os.replace).

Inputs: a FIFO, a device or a folder is refused at once (stat before open, then a non-blocking open
and fstat, so a FIFO swapped in between cannot block us), and a file larger than the caller's bound
is refused before it is read.

Outputs: a reader never sees a half-written file. A symlink is followed (the file it points to is
replaced, the link stays); a folder, a FIFO or a device is refused; the permissions of a file
replaced are kept; a read-only file is refused. On any exception (Ctrl-C and the CLI's SIGTERM
included) the temporary file is removed and the target is left as it was. `check_output` runs the
same checks up front, so a command can refuse a bad path before it spends time learning.
"""

import contextlib
import errno
import json
import os
import stat
import tempfile
from collections.abc import Iterator
from typing import IO

from tmaze.core.errors import EnvironmentFailure, TmazeError

# errno of a write that failed because of the machine (exit 1), not because of the path (exit 2)
ENVIRONMENT_ERRNOS = frozenset(
    {errno.ENOSPC, errno.EIO, errno.EFBIG, errno.EDQUOT, errno.EROFS, errno.ENXIO}
)


def _kind(mode: int) -> str:
    """What a non-regular file is, in words."""
    for test, name in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _os_error(path: str, e: OSError, doing: str) -> TmazeError:
    """The one-line error for an OSError on `path`: exit 1 for the machine's fault, else 2."""
    if isinstance(e, FileNotFoundError):
        return TmazeError(f"{path}: no such file")
    kind = EnvironmentFailure if e.errno in ENVIRONMENT_ERRNOS else TmazeError
    return kind(f"{path}: cannot {doing}: {e.strerror or e}")


@contextlib.contextmanager
def open_regular(path, max_bytes: int | None = None, what: str = "file") -> Iterator[IO[bytes]]:
    """Open a regular file for binary reading; TmazeError for a folder, FIFO, device, a missing or
    unreadable file, or one larger than `max_bytes`. Never blocks on a FIFO."""
    path = os.fspath(path)
    if path == "":
        raise TmazeError(f"empty {what} name")
    try:
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            raise TmazeError(f"{path}: is {_kind(mode)}, not a {what}")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise _os_error(path, e, "read") from None
    f = os.fdopen(fd, "rb")
    with f:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):  # swapped for something else since the stat
            raise TmazeError(f"{path}: is {_kind(st.st_mode)}, not a {what}")
        if max_bytes is not None and st.st_size > max_bytes:
            raise TmazeError(
                f"{path}: {st.st_size} bytes, more than a {what} can hold here "
                f"({max_bytes} bytes at most)"
            )
        os.set_blocking(fd, True)
        yield f


def read_regular(path, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most `max_bytes` (see open_regular)."""
    name = os.fspath(path)
    with open_regular(name, max_bytes, what) as f:
        size = os.fstat(f.fileno()).st_size
        try:
            data = f.read(size + 1)  # read(n) allocates n bytes first: the size, not the bound
        except OSError as e:
            raise _os_error(name, e, "read") from None
    if len(data) > size:
        raise TmazeError(f"{name}: the file grew while being read")
    return data


def real_target(path) -> str:
    """The file a write to `path` must replace: symlinks followed (the link itself is kept)."""
    return os.path.realpath(os.fspath(path))


def check_output(path, what: str = "output file") -> str:
    """Refuse, before any work, a path an atomic write could not replace; returns the real target.

    TmazeError for an empty name, a missing or unwritable folder, a target that is a folder, FIFO or
    device, or a read-only file."""
    name = os.fspath(path)
    if name == "":
        raise TmazeError(f"empty {what} name")
    target = real_target(name)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise _os_error(name, e, "write") from None
    if st is not None:
        if not stat.S_ISREG(st.st_mode):
            raise TmazeError(f"{name}: is {_kind(st.st_mode)}; refusing to replace it with a file")
        if not st.st_mode & 0o222:
            raise TmazeError(f"{name}: is read-only; not replacing it")
    folder = os.path.dirname(target)
    if not os.path.isdir(folder):
        raise TmazeError(f"{name}: cannot write: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise TmazeError(f"{name}: cannot write: no permission to create files in {folder}")
    return target


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", encoding: str | None = "utf-8") -> Iterator[IO]:
    """Open a temporary file beside the real target of `path`; on success it replaces the target.

    `mode` is "w" (text, `encoding`, "\\n" newlines) or "wb". A path check_output refuses raises
    TmazeError; a full disk or I/O error while writing raises EnvironmentFailure (exit 1); an
    exception inside the block removes the temporary file. A replaced file keeps its permissions."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open mode must be 'w' or 'wb', not {mode!r}")
    name = os.fspath(path)
    target = check_output(name)
    folder, base = os.path.split(target)
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix="." + base + ".", suffix=".tmp")
    except OSError as e:
        raise _os_error(name, e, "write") from None
    try:
        if mode == "wb":
            f = os.fdopen(fd, "wb")
        else:
            f = os.fdopen(fd, "w", encoding=encoding, newline="\n")
        with f:
            yield f
            try:
                f.flush()
                os.fsync(f.fileno())
            except OSError as e:
                raise _os_error(name, e, "write") from None
        _copy_permissions(target, tmp)
        try:
            os.replace(tmp, target)
        except OSError as e:
            raise _os_error(name, e, "write") from None
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise _os_error(name, e, "write") from None  # a write inside the block failed
        raise


def _copy_permissions(target: str, tmp: str) -> None:
    """Give the new file the old one's mode (and owner, as root); a new file the mode a plain
    open() would give (mkstemp creates 0600)."""
    try:
        st = os.stat(target)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        return
    os.chmod(tmp, stat.S_IMODE(st.st_mode))
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        with contextlib.suppress(OSError):
            os.chown(tmp, st.st_uid, st.st_gid)


def atomic_write(path, data: str | bytes) -> None:
    """Write `data` (str as UTF-8, or bytes) to `path` atomically."""
    with atomic_open(path, "wb" if isinstance(data, bytes) else "w") as f:
        f.write(data)


def strict_json(obj, **kwargs) -> str:
    """json.dumps that refuses NaN and Infinity (they are not JSON): a ValueError is a bug."""
    return json.dumps(obj, allow_nan=False, **kwargs)

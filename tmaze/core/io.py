"""Files in and out, safely: the one input policy and the one output policy of every command.

Inputs (mazes, specs, policies, results files): only a regular file is read. A FIFO, a device, a
socket or a folder is refused at once (stat before open, then a non-blocking open and fstat, so a
FIFO swapped in between cannot block us), and a file larger than the caller's cap
(tmaze.core.limits) is refused before it is read; a file that claims size 0 (a /proc file) is
read only up to the cap. Symlinks are followed; a dangling one is named as such.

Outputs: a reader never sees a half-written file. A file is written to a temporary file beside
its real target (symlinks followed: the file pointed to is replaced, the link stays), fsynced, then
`os.replace`d over it. A folder, a FIFO or a device is refused; the permissions of a file replaced
are kept; a read-only file is refused. On any exception (Ctrl-C and the CLI's SIGTERM included)
the temporary file is removed and the target is left as it was.

Before the work: `check_output` (and `check_output_folder` for a folder of outputs) runs the same
checks up front and creates and removes a probe file where the output will go, so a place that
cannot take a file (/proc, a read-only mount, a missing folder) is refused before any learning,
with the system's own reason. `check_distinct` refuses an output that is one of the command's
inputs (the same file by path, symlink or hard link), or two outputs that are one file.

Messages name the file and the problem as the system reports it: a dangling symlink is "a
dangling symlink to X", a read-only mount "Read-only file system", a missing folder "does not
exist".
"""

import contextlib
import errno
import hashlib
import json
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from typing import IO

from tmaze.core.errors import EnvironmentFailure, TmazeError

# errno of a write that failed because of the machine (exit 1), not because of the path (exit 2)
ENVIRONMENT_ERRNOS = frozenset(
    {errno.ENOSPC, errno.EIO, errno.EFBIG, errno.EDQUOT, errno.EROFS, errno.ENXIO}
)

_CHUNK = 1 << 20  # read size past a file's stated size (a /proc file says 0)


def _kind(mode: int) -> str:
    """What a non-regular file is, in words."""
    for test, name in (
        (stat.S_ISREG, "a regular file"),
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def missing_reason(path: str) -> str:
    """Why `path` is not there: a dangling symlink (and to what), or no such file."""
    if os.path.islink(path):
        try:
            return f"a dangling symlink to {os.readlink(path)}"
        except OSError:
            return "a dangling symlink"
    return "no such file"


def _os_error(path: str, e: OSError, doing: str) -> TmazeError:
    """The one-line error for an OSError on `path`: exit 1 for the machine's fault, else 2."""
    if isinstance(e, FileNotFoundError) and doing == "read":
        return TmazeError(f"{path}: {missing_reason(path)}")
    if isinstance(e, NotADirectoryError):  # a part of the path is a file
        return TmazeError(f"{path}: cannot {doing}: {_not_a_folder(os.path.dirname(path) or '.')}")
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
            raise TooBig(path, st.st_size, max_bytes, what)
        os.set_blocking(fd, True)
        yield f


class TooBig(TmazeError):
    """An input larger than its cap; `size` says how large (a text: "more than N" for a file
    that states no size)."""

    def __init__(self, path: str, size: int | str, max_bytes: int, what: str):
        super().__init__(
            f"{path}: {size} bytes, more than a {what} may hold ({max_bytes} bytes at most)"
        )
        self.size = size


def read_regular(path, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most `max_bytes` (see open_regular)."""
    name = os.fspath(path)
    with open_regular(name, max_bytes, what) as f:
        size = os.fstat(f.fileno()).st_size
        try:
            data = f.read(size + 1)  # read(n) allocates n bytes first: the stated size, not the cap
            if len(data) > size:  # more than it said (a /proc file, a file still growing)
                buf = bytearray(data)
                while len(buf) <= max_bytes:
                    part = f.read(min(_CHUNK, max_bytes + 1 - len(buf)))
                    if not part:
                        break
                    buf += part
                if len(buf) > max_bytes:
                    raise TooBig(name, f"more than {max_bytes}", max_bytes, what)
                data = bytes(buf)
        except OSError as e:
            raise _os_error(name, e, "read") from None
    return data


def real_target(path) -> str:
    """The file a write to `path` must replace: symlinks followed (the link itself is kept)."""
    try:
        return os.path.realpath(os.fspath(path))
    except OSError:  # a part of it cannot be looked at (/proc/1/fd/0 without the right): as is
        return os.path.abspath(os.fspath(path))


def fitting_name(folder: str, name: str, end: str = "", room: int = 0) -> str:
    """`name + end`, or when that is past the name limit of `folder`'s file system (less `room`
    bytes kept for a caller's own additions), `name` cut short, then `~`, a digest of the whole
    `name`, and `end`: a name made from a valid one (a dot before it, a suffix after) stays
    valid, and distinct names stay distinct."""
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):  # no such folder yet, or no pathconf here
        limit = 255
    limit -= room
    if len(os.fsencode(name + end)) <= limit:
        return name + end
    tail = f"~{hashlib.sha256(os.fsencode(name)).hexdigest()[:16]}{end}"
    while name and len(os.fsencode(name + tail)) > limit:
        name = name[:-1]  # by characters, never through a multibyte one
    return name + tail


_MKSTEMP_ROOM = len("12345678.tmp")
"""Bytes that mkstemp adds after atomic_open's prefix: its 8 random characters and `.tmp`."""


def _probe(folder: str, name: str, make=tempfile.mkstemp) -> None:
    """Create and remove a file (or, with tempfile.mkdtemp, a folder) in `folder`: the one true
    test that a write there can work (root passes os.access everywhere, /proc takes no file)."""
    if not os.path.isdir(folder):
        raise TmazeError(f"{name}: cannot write: {_not_a_folder(folder)}")
    try:
        made = make(dir=folder, prefix=".tmaze-probe.")
    except OSError as e:
        raise _os_error(name, e, f"create files in {folder}") from None
    if isinstance(made, tuple):
        os.close(made[0])
        os.unlink(made[1])
    else:
        os.rmdir(made)


def _not_a_folder(folder: str) -> str:
    """Why `folder`, where a file should go, is not one: missing, or something else."""
    if not os.path.lexists(folder):
        parent = folder
        while parent and not os.path.lexists(parent):
            parent = os.path.dirname(parent)
        if parent and os.path.exists(parent) and not os.path.isdir(parent):
            return f"{parent} is {_kind(os.stat(parent).st_mode)}, not a folder"
        return f"the folder {folder} does not exist"
    if not os.path.exists(folder):
        return f"{folder} is {missing_reason(folder)}"
    return f"{folder} is {_kind(os.stat(folder).st_mode)}, not a folder"


def check_output(path, what: str = "output file") -> str:
    """Refuse, before any work, a path an atomic write could not replace; returns the real target.

    TmazeError for an empty name, a missing folder or one that takes no file, a target that is a
    folder, FIFO or device, or a read-only file."""
    name = os.fspath(path)
    target = _replaceable_target(name, what)
    _probe(os.path.dirname(target), name)
    return target


def _replaceable_target(name: str, what: str) -> str:
    """The real target of `name`, refused when it exists and a new file may not replace it."""
    if name == "":
        raise TmazeError(f"empty {what} name")
    target = real_target(name)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return target
    except NotADirectoryError:
        raise TmazeError(
            f"{name}: cannot write: {_not_a_folder(os.path.dirname(target))}"
        ) from None
    except OSError as e:
        raise _os_error(name, e, "write") from None
    if not stat.S_ISREG(st.st_mode):
        raise TmazeError(f"{name}: is {_kind(st.st_mode)}; refusing to replace it with a file")
    if not st.st_mode & 0o222:
        raise TmazeError(f"{name}: is read-only; not replacing it")
    return target


def check_output_folder(path, what: str = "output folder") -> str:
    """Refuse, before any work, a folder that cannot be made or take files; returns its real path.
    Nothing is created: a missing folder is made by the writer, once there is something to write."""
    name = os.fspath(path)
    if name == "":
        raise TmazeError(f"empty {what} name")
    target = real_target(name)
    if os.path.lexists(name) and not os.path.exists(name):
        raise TmazeError(f"{name}: is {missing_reason(name)}, not a folder")
    if os.path.exists(target):
        if not os.path.isdir(target):
            raise TmazeError(f"{name}: is {_kind(os.stat(target).st_mode)}, not a folder")
        _probe(target, name)
        return target
    parent = target
    while not os.path.lexists(parent):  # the nearest existing ancestor must take a new folder
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise TmazeError(f"{name}: cannot create the {what}: {parent} is not a folder")
    _probe(parent, name, tempfile.mkdtemp)
    return target


def file_identity(path) -> tuple:
    """What makes two paths one file: (device, inode) when it exists (symlinks and hard links
    included), else its real path."""
    name = os.fspath(path)
    try:
        st = os.stat(name)
    except (OSError, ValueError):
        return ("path", real_target(name))
    return ("inode", st.st_dev, st.st_ino)


def check_distinct(inputs: Iterable[tuple[str, str]], outputs: Iterable[tuple[str, str]]) -> None:
    """Refuse (TmazeError) an output that is one of the inputs, or two outputs that are one file.
    `inputs` and `outputs` are (what, path) pairs, e.g. ("maze file", "m.txt")."""
    seen = {}
    for what, path in inputs:
        seen.setdefault(file_identity(path), ("input", what, os.fspath(path)))
    for what, path in outputs:
        name = os.fspath(path)
        if name == "":
            continue  # check_output names it
        key = file_identity(name)
        if key in seen:
            role, other, other_path = seen[key]
            if role == "input":
                raise TmazeError(
                    f"{name}: the {what} would overwrite the {other} {other_path}, an input of "
                    "this command; give another file"
                )
            raise TmazeError(f"{name}: the {what} and the {other} ({other_path}) are one file")
        seen[key] = ("output", what, name)


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", encoding: str | None = "utf-8") -> Iterator[IO]:
    """Open a temporary file beside the real target of `path`; on success it replaces the target.

    `mode` is "w" (text, `encoding`, "\\n" newlines) or "wb". A path check_output refuses raises
    TmazeError; a full disk or I/O error while writing raises EnvironmentFailure (exit 1); an
    exception inside the block removes the temporary file. A replaced file keeps its permissions."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open mode must be 'w' or 'wb', not {mode!r}")
    name = os.fspath(path)
    target = _replaceable_target(name, "output file")
    folder, base = os.path.split(target)
    if not os.path.isdir(folder):
        raise TmazeError(f"{name}: cannot write: {_not_a_folder(folder)}")
    try:
        prefix = fitting_name(folder, "." + base, ".", room=_MKSTEMP_ROOM)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=prefix, suffix=".tmp")
    except OSError as e:
        raise _os_error(name, e, f"create files in {folder}") from None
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

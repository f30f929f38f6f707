"""The results file of a sweep: JSON Lines, one record per finished job, one writer at a time.

`ResultsFile` appends one line per finished job (one write, flushed and fsynced), so a crash loses
at most the running jobs and can only tear the last line. Opening it refuses a file that is not a
tmaze results file (no line of it is a record with a job_id), leaving it untouched; keeps a last
record whose newline is missing (restoring the newline); removes only a truly torn tail (bytes
that are not a whole record after the last record), keeping them beside the file in
`.NAME.torn`; and repairs the real file when the name is a symlink, never the link itself.

The lock (`.NAME.lock`) and the status file (`.NAME.status.json`, which `--status` reads while the
sweep runs) are named after the real file, so a second writer through another name or a symlink
is refused too; a NAME too long for them is shortened with a digest of it (`beside`). The writer
also holds an flock on the results file itself, taken before it reads or repairs anything, which
refuses a second writer through a hard link.
"""

import contextlib
import errno
import os
import socket
import stat
import time
from dataclasses import dataclass, field

from tmaze.batch.process import start_token
from tmaze.core.errors import EnvironmentFailure, TmazeError
from tmaze.records.record import (
    dumps,
    jsonl_line,
    parse_json,
    parse_record,
    read_bytes,
    split_lines,
)


def beside(path, suffix: str) -> str:
    """`.NAME<suffix>` next to the real file `path` names (through symlinks); when that is past the
    file system's name limit, NAME is cut short and followed by a digest of the whole of it
    (tmaze.core.io.fitting_name)."""
    from tmaze.core.io import fitting_name

    folder, name = os.path.split(os.path.realpath(os.fspath(path)))
    return os.path.join(folder, fitting_name(folder, f".{name}", suffix))


@dataclass
class Contents:
    """What a results file holds: its records, and what opening it would repair."""

    records: list = field(default_factory=list)
    kept: bytes = b""
    """The file's bytes without the torn tail, the missing newline restored."""
    torn: bytes = b""
    """A torn tail (a job cut off mid-write, or zeros after a power loss)."""
    unterminated: bool = False
    """The last record lacked its newline."""


def _is_record(raw: bytes, require_job_id: bool) -> bool:
    try:
        value = parse_json(raw)
    except ValueError:
        return False
    return isinstance(value, dict) and (not require_job_id or isinstance(value.get("job_id"), str))


def _not_results(path, problem: str, for_batch: bool) -> TmazeError:
    """Someone else's file: batch leaves it untouched (give another -o FILE); report says so."""
    hint = "; left untouched: give another -o FILE" if for_batch else ""
    return TmazeError(f"{path}: not a tmaze results file ({problem}){hint}")


def scan(path, data: bytes, require_job_id: bool = True) -> Contents:
    """Split a results file's bytes into records, the torn tail and what is kept. A file whose
    first line is not a record is someone's, not ours: TmazeError, as for a bad line further on
    ("FILE:LINE: problem"). Torn: the bytes after the last newline unless they are a whole record,
    and lines of NULs at the end (zero-filled blocks after a power loss)."""
    lines, tail = split_lines(data)
    out = Contents()

    def is_record(raw):
        return _is_record(raw, require_job_id)

    if is_record(tail):
        lines.append((data.count(b"\n") + 1, tail))
        out.unterminated = True
    else:
        out.torn = tail
    # Zero-filled blocks after a power loss: complete lines of NULs at the end are torn too.
    while lines and b"\0" in lines[-1][1] and not is_record(lines[-1][1]):
        out.torn = lines.pop()[1] + b"\n" + out.torn
    if lines and not is_record(lines[0][1]):  # someone's file, not ours
        lineno, raw = lines[0]
        try:
            parse_record(raw, f"line {lineno}")
            problem = f"line {lineno}: a record without job_id"
        except TmazeError as e:
            problem = str(e)
        raise _not_results(path, problem, require_job_id)
    text = out.torn.strip(b"\0 \t\r\n")
    if text and not lines and not text.startswith(b"{"):
        raise _not_results(path, "its text is not JSON records", require_job_id)
    kept = []
    for lineno, raw in lines:
        record = parse_record(raw, f"{path}:{lineno}")
        if require_job_id and not isinstance(record.get("job_id"), str):
            raise TmazeError(f"{path}:{lineno}: not a batch record (no job_id)")
        status = record.get("status")
        if status not in (None, "ok", "failed"):  # done, or to run again
            raise TmazeError(f"{path}:{lineno}: status must be ok or failed, not {status!r}")
        out.records.append(record)
        kept.append(raw)
    out.kept = b"".join(raw + b"\n" for raw in kept)
    return out


def read_contents(path, require_job_id: bool = True) -> Contents:
    """The contents of a results file; a missing file holds nothing."""
    path = os.fspath(path)
    try:
        data = read_bytes(path)
    except FileNotFoundError:
        return Contents()
    return scan(path, data, require_job_id)


def read_results(path) -> list[dict]:
    """The records of a results file, without repairing anything (for --dry-run and --status)."""
    return read_contents(path).records


def _repair(path, contents: Contents) -> list[str]:
    """Rewrite the real file without its torn tail (keeping the tail beside it) and with its last
    newline; the lines to say on stderr."""
    from tmaze.core.io import atomic_write

    notes = []
    real = os.path.realpath(path)
    if contents.torn:
        torn_path = beside(path, ".torn")
        _keep_torn(torn_path, contents.torn + b"\n")
        notes.append(
            f"{path}: removed a torn last line ({len(contents.torn)} bytes, a job cut off "
            f"mid-write); its bytes are kept in {torn_path}"
        )
    if contents.torn or contents.unterminated:
        atomic_write(real, contents.kept)
    if contents.unterminated and not contents.torn:
        notes.append(f"{path}: the last record had no newline; restored it")
    return notes


def open_for_append(path) -> int:
    """A descriptor appending to the regular file `path` (created if missing). Never blocks: a
    FIFO, a device or a folder in its place is a TmazeError (exit 2); OSError otherwise."""
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as e:
        if e.errno in (errno.ENXIO, errno.EISDIR):  # a FIFO nobody reads, a folder
            raise TmazeError(f"{path}: is not a regular file") from None
        raise
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise TmazeError(f"{path}: is not a regular file")
    os.set_blocking(fd, True)
    return fd


def _write_error(path, e: OSError, doing: str, after: str = "") -> TmazeError:
    """`PATH: doing: strerror after`, exit 1 (a full disk, an I/O error) unless the path is at
    fault (exit 2)."""
    from tmaze.core.io import ENVIRONMENT_ERRNOS

    kind = EnvironmentFailure if e.errno in ENVIRONMENT_ERRNOS else TmazeError
    return kind(f"{path}: {doing}: {e.strerror or e}{after}")


def _keep_torn(torn_path: str, data: bytes) -> None:
    """Append a torn tail to `.NAME.torn`; on failure (a full disk) leave that file as it was
    (no empty or half-written one) and raise."""
    existed = os.path.exists(torn_path)
    try:
        fd = open_for_append(torn_path)
        try:
            size = os.fstat(fd).st_size
            try:
                view = memoryview(data)
                while view:
                    view = view[os.write(fd, view) :]
                os.fsync(fd)
            except OSError:
                with contextlib.suppress(OSError):
                    os.ftruncate(fd, size)
                raise
        finally:
            os.close(fd)
    except OSError as e:
        if not existed:
            with contextlib.suppress(OSError):
                os.unlink(torn_path)
        raise _write_error(torn_path, e, "cannot keep the torn tail") from None


def _fsync_dir(folder: str) -> None:
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _try_flock(fd: int) -> bool:
    """Take an exclusive flock on `fd` without waiting; False when another holds it (True where
    there are no flocks: not POSIX)."""
    try:
        import fcntl
    except ImportError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


class ResultsFile:
    """The JSONL results of a sweep, opened for appending by one writer (an exclusive lock).

    `open()` repairs the file and returns the records already there (`notes` says what was
    repaired); `append(record)` writes one line, flushed and fsynced before it returns."""

    def __init__(self, path, inherited_lock: int | None = None):
        """`inherited_lock`: the descriptor of this file's lock, already held, handed over by
        the process that started this one (tmaze.batch.detach)."""
        self.path = os.fspath(path)
        self._file = None
        self._lock = None
        self._inherited_lock = inherited_lock
        self._new_lock = None  # the lock file's path when this writer created it
        self.notes = []

    def open(self, drop_failed_ids=()) -> list[dict]:
        """Lock, repair, and read. Records whose job_id is in `drop_failed_ids` and that failed are
        removed from the file (atomically), so those jobs run again."""
        from tmaze.core.io import atomic_write

        self.take_lock()
        self._file = self._open_locked()  # before reading: a second writer repairs nothing
        try:
            contents = read_contents(self.path)
        except TmazeError:  # someone's file, left untouched: and no lock file left beside it
            self._remove_new_lock()
            raise
        self.notes = _repair(self.path, contents)
        records = contents.records
        drop = set(drop_failed_ids)
        if any(r.get("status") == "failed" and r["job_id"] in drop for r in records):
            records = [
                r for r in records if not (r.get("status") == "failed" and r["job_id"] in drop)
            ]
            atomic_write(os.path.realpath(self.path), b"".join(jsonl_line(r) for r in records))
        if not os.path.samestat(os.fstat(self._file.fileno()), os.stat(self.path)):
            # rewritten by a rename: append to the new file, locked before the old is let go
            old, self._file = self._file, self._open_locked()
            old.close()
        return records

    def _open_locked(self):
        """The results file, opened for appending, with an flock held on it. The lock file is
        named after one name of the file: this lock refuses a second writer through another
        name of it (a hard link)."""
        existed = os.path.exists(self.path)
        try:
            file = os.fdopen(open_for_append(self.path), "ab", buffering=0)
        except OSError as e:
            raise _write_error(self.path, e, "cannot write") from None
        if not existed:
            _fsync_dir(os.path.dirname(os.path.realpath(self.path)))  # the new name is durable
        if not _try_flock(file.fileno()):
            file.close()
            self._remove_new_lock()
            raise TmazeError(
                f"{self.path}: another tmaze batch is writing it (through another name: "
                "a hard link)"
            )
        return file

    def take_lock(self) -> None:
        try:
            import fcntl  # noqa: F401  (only whether flocks exist here)
        except ImportError:  # not POSIX: no lock, single writer is the user's business
            return
        lock_path = beside(self.path, ".lock")
        if self._adopt_lock(lock_path):
            return
        self._new_lock = None if os.path.lexists(lock_path) else lock_path
        try:
            self._lock = os.fdopen(open_for_append(lock_path), "a")
        except OSError as e:
            raise _write_error(lock_path, e, "cannot create lock file") from None
        if not _try_flock(self._lock.fileno()):
            self._lock.close()
            self._lock = None
            raise TmazeError(
                f"{self.path}: another tmaze batch is writing it (lock held on {lock_path})"
            ) from None

    def _remove_new_lock(self) -> None:
        """Remove the lock file this writer created (still holding it), then release it."""
        if self._lock is not None and self._new_lock is not None:
            with contextlib.suppress(OSError):
                os.unlink(self._new_lock)
        self.close()

    def _adopt_lock(self, lock_path: str) -> bool:
        """Keep the inherited lock when it is this file's lock (the same file), else drop it."""
        import fcntl

        fd, self._inherited_lock = self._inherited_lock, None
        if fd is None:
            return False
        try:
            held, here = os.fstat(fd), os.stat(lock_path)
            if (held.st_dev, held.st_ino) == (here.st_dev, here.st_ino):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # ours already: succeeds at once
                self._lock = os.fdopen(fd, "a")
                return True
        except OSError:
            pass
        with contextlib.suppress(OSError):
            os.close(fd)
        return False

    def lock_fileno(self) -> int | None:
        """The descriptor of the lock held (to hand it to a detached sweep), or None."""
        return self._lock.fileno() if self._lock is not None else None

    def append(self, record: dict) -> None:
        """Write one whole line and fsync it. A crash can only tear the last line, which open()
        removes; a write that fails (a full disk) is cut off at once, so the file ends with the
        last whole record, and raises EnvironmentFailure naming the file."""
        line = memoryview(jsonl_line(record))
        fd = self._file.fileno()
        size = os.fstat(fd).st_size
        try:
            while line:
                line = line[os.write(fd, line) :]  # a short write, then the error
            os.fsync(fd)
        except OSError as e:
            with contextlib.suppress(OSError):  # freeing blocks works on a full disk too
                os.ftruncate(fd, size)
                os.fsync(fd)
            raise _write_error(
                self.path,
                e,
                "cannot write a record",
                "; the records before it are kept",
            ) from None

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        if self._lock is not None:
            self._lock.close()  # releases the flock
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_status(path, status: dict) -> None:
    """The writer's status beside the results (atomic: a reader sees the old or the new one).
    On a full disk, where no new file fits, the old one is overwritten in place (a reader may
    see it half-written and ignore it: better than a stale "running"). A status that cannot be
    written at all is no reason to stop the sweep."""
    from tmaze.core.io import atomic_write

    pid = os.getpid()
    status = dict(
        status, pid=pid, token=start_token(pid), host=socket.gethostname(), updated=time.time()
    )
    data = (dumps(status) + "\n").encode()
    target = beside(path, ".status.json")
    try:
        atomic_write(target, data)
    except (OSError, TmazeError):
        _overwrite_regular(target, data)


def _overwrite_regular(path: str, data: bytes) -> None:
    """Overwrite an existing regular file in place, best effort (never a FIFO: no blocking)."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_WRONLY | getattr(os, "O_NONBLOCK", 0))
        try:
            if stat.S_ISREG(os.fstat(fd).st_mode):
                os.write(fd, data)
                os.ftruncate(fd, len(data))
        finally:
            os.close(fd)


def lock_held(path) -> bool | None:
    """Whether some process holds the lock of the results file `path`, read from /proc/locks
    without touching the lock (taking it, even for a moment, could refuse a sweep starting
    then). None where this system cannot tell."""
    try:
        inode = os.stat(beside(path, ".lock")).st_ino
    except FileNotFoundError:
        return False  # no lock file: nobody has ever written here
    except OSError:
        return None
    try:
        with open("/proc/locks") as f:
            lines = f.read(1 << 22).splitlines()
    except OSError:
        return None
    for line in lines:  # "1: FLOCK  ADVISORY  WRITE 4242 fe:00:2156258 0 EOF"
        words = line.split()
        if "FLOCK" not in words or "->" in words:  # "->": a request waiting, not a holder
            continue
        where = words.index("FLOCK") + 4
        if where < len(words) and words[where].rsplit(":", 1)[-1] == str(inode):
            return True
    return False


STATUS_MAX_BYTES = 1 << 20
"""A status file is a few hundred bytes (a line per running job): a bigger one is not ours."""


def read_status(path) -> dict | None:
    """The last status the writer left beside `path`, or None (none, not a regular file, too
    big, not JSON, not a table)."""
    from tmaze.core.io import read_regular

    try:
        value = parse_json(read_regular(beside(path, ".status.json"), STATUS_MAX_BYTES))
    except (OSError, ValueError, TmazeError):
        return None
    return value if isinstance(value, dict) else None


def _report_items(path) -> tuple[list, list[str]]:
    """(line number, record) of one file for `tmaze report`, and notes: the JSONL of `tmaze batch`
    (a torn last line is skipped, not repaired) or the JSON / JSONL of `tmaze bench --json`."""
    from tmaze.records.record import read_records

    path = os.fspath(path)
    try:
        data = read_bytes(path)
    except FileNotFoundError as e:
        raise TmazeError(f"{path}: cannot read: {e.strerror}") from None
    if data.lstrip().startswith(b"["):  # a JSON array (tmaze bench --json out.json)
        return list(enumerate(read_records(path, validate=False), 1)), []
    contents = scan(path, data, require_job_id=False)
    numbers = [n for n, _ in split_lines(contents.kept)[0]]
    notes = [f"{path}: skipped a torn last line (a job cut off mid-write)"] if contents.torn else []
    return list(zip(numbers, contents.records, strict=True)), notes


def read_report(paths) -> tuple[list[dict], list[dict], list[str]]:
    """(finished records, failed records, notes) of results files, merged. Records of the same
    job_id (a file given twice, shards that overlap) count once, with a note; a finished record
    wins over a failed one. Finished records are validated: "FILE:LINE: problem"."""
    from tmaze.records.record import RecordError, validate_record

    ok, failed, notes = {}, {}, []
    duplicates = 0
    for path in paths:
        items, file_notes = _report_items(path)
        notes += file_notes
        for lineno, record in items:
            key = record.get("job_id")
            if key is None:  # bench records have no job_id: each is its own run
                key = ("line", os.fspath(path), lineno)
            if key in ok or (key in failed and record.get("status") == "failed"):
                duplicates += 1
                continue
            if record.get("status") == "failed":
                failed[key] = record
                continue
            try:
                validate_record(record)
            except RecordError as e:
                raise TmazeError(f"{path}:{lineno}: {e}") from None
            duplicates += failed.pop(key, None) is not None
            ok[key] = record
    if duplicates:
        notes.append(
            f"ignored {duplicates} duplicate record{'s' * (duplicates > 1)} of the same "
            "job_id (counted once)"
        )
    return list(ok.values()), list(failed.values()), notes

"""Files in and out: atomic writes to the real target (symlinks followed, special files, folders and
read-only files refused, permissions kept, no temporary left), and inputs that are regular files."""

import errno
import math
import os
import stat

import pytest

from tmaze.core.errors import EnvironmentFailure, TmazeError
from tmaze.core.io import (
    atomic_open,
    atomic_write,
    check_distinct,
    check_output,
    check_output_folder,
    read_regular,
    strict_json,
)


def test_atomic_write_text_and_bytes(tmp_path):
    path = tmp_path / "f.txt"
    atomic_write(path, "héllo\n")
    assert path.read_bytes() == "héllo\n".encode()
    atomic_write(path, b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"
    assert os.listdir(tmp_path) == ["f.txt"]
    # Permissions as a plain open() would give, not mkstemp's 0600.
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_atomic_write_takes_any_name_the_file_system_takes(tmp_path):
    """The temporary file beside the target (`.NAME.` and mkstemp's part) fits the name limit
    too: a name of the limit's length is written, and twice (a replace), with no temporary left."""
    path = tmp_path / ("y" * os.pathconf(tmp_path, "PC_NAME_MAX"))
    atomic_write(path, b"one")
    atomic_write(path, b"two")
    assert path.read_bytes() == b"two"
    assert os.listdir(tmp_path) == [path.name]


def test_a_replaced_file_keeps_its_permissions(tmp_path):
    path = tmp_path / "f.txt"
    path.write_text("old")
    path.chmod(0o640)
    atomic_write(path, "new")
    assert path.read_text() == "new" and stat.S_IMODE(path.stat().st_mode) == 0o640


def test_a_symlink_is_followed_and_kept(tmp_path):
    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "f.txt"
    target.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    atomic_write(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
    assert sorted(os.listdir(tmp_path / "real")) == ["f.txt"]
    dangling = tmp_path / "dangling.txt"
    dangling.symlink_to(tmp_path / "real" / "new.txt")
    atomic_write(dangling, "made")  # a link to a file not yet there: the file is created
    assert dangling.is_symlink() and (tmp_path / "real" / "new.txt").read_text() == "made"


def test_exception_inside_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "f.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError), atomic_open(path) as f:
        f.write("new, half")
        raise RuntimeError("boom")
    with pytest.raises(KeyboardInterrupt), atomic_open(path) as f:
        f.write("new, half")
        raise KeyboardInterrupt
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["f.txt"]


def test_a_full_disk_is_an_environment_failure_and_leaves_nothing(tmp_path):
    path = tmp_path / "f.txt"
    path.write_text("old")
    with pytest.raises(EnvironmentFailure, match="No space left on device") as e:
        with atomic_open(path) as f:
            f.write("new")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert e.value.exit_status == 1 and str(path) in str(e.value)
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["f.txt"]


def test_unwritable_places_are_user_errors(tmp_path):
    with pytest.raises(TmazeError, match="folder .* does not exist"):
        atomic_write(tmp_path / "missing" / "f.txt", "x")
    with pytest.raises(TmazeError, match="is a directory; refusing"):
        atomic_write(tmp_path, "x")
    with pytest.raises(TmazeError, match="empty output file name"):
        atomic_write("", "x")
    assert os.listdir(tmp_path) == []
    with pytest.raises(ValueError):
        with atomic_open(tmp_path / "f", "a"):
            pass


def test_special_files_are_never_replaced(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for special in (fifo, "/dev/null", "/dev/full"):
        with pytest.raises(TmazeError, match="refusing to replace it"):
            check_output(special)
        with pytest.raises(TmazeError):
            atomic_write(special, "x")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and stat.S_ISCHR(os.stat("/dev/null").st_mode)
    assert os.listdir(tmp_path) == ["fifo"]


def test_a_read_only_file_is_refused_and_kept(tmp_path):
    path = tmp_path / "ro.txt"
    path.write_text("mine")
    path.chmod(0o444)
    with pytest.raises(TmazeError, match="read-only"):
        atomic_write(path, "x")
    assert path.read_text() == "mine" and stat.S_IMODE(path.stat().st_mode) == 0o444


def test_inputs_are_regular_files_of_bounded_size(tmp_path):
    path = tmp_path / "f"
    path.write_bytes(b"abc")
    assert read_regular(path, 3) == b"abc"
    with pytest.raises(TmazeError, match="3 bytes, more than"):
        read_regular(path, 2)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)  # nobody writes it: reading would block forever
    for bad, kind in (
        (fifo, "a FIFO"),
        ("/dev/zero", "a character device"),
        (tmp_path, "a directory"),
        (tmp_path / "no", "no such file"),
    ):
        with pytest.raises(TmazeError, match=kind):
            read_regular(bad, 10, "maze file")
    with pytest.raises(TmazeError, match="empty"):
        read_regular("", 10)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_an_unreadable_input_is_a_user_error(tmp_path):
    path = tmp_path / "f"
    path.write_text("x")
    path.chmod(0)
    with pytest.raises(TmazeError, match="cannot read: Permission denied"):
        read_regular(path, 10)


def test_strict_json_refuses_nan_and_infinity():
    assert strict_json({"a": 1.5}) == '{"a": 1.5}'
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError):
            strict_json({"x": bad})


def test_a_proc_file_that_states_no_size_is_read_up_to_the_cap():
    assert os.stat("/proc/self/status").st_size == 0
    assert b"VmSize" in read_regular("/proc/self/status", 1 << 20)
    with pytest.raises(TmazeError, match="more than 10 bytes"):
        read_regular("/proc/self/status", 10)


def test_a_dangling_symlink_is_named_as_such(tmp_path):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "gone")
    with pytest.raises(TmazeError, match=f"a dangling symlink to {tmp_path / 'gone'}$"):
        read_regular(link, 10)
    with pytest.raises(TmazeError, match="dangling symlink.*not a folder"):
        check_output_folder(link)


def test_an_output_folder_is_checked_without_being_made(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(TmazeError, match="is a regular file, not a folder"):
        check_output_folder(tmp_path / "f")
    with pytest.raises(TmazeError, match="f is not a folder"):
        check_output_folder(tmp_path / "f" / "sub")
    with pytest.raises(TmazeError, match="empty"):
        check_output_folder("")
    with pytest.raises(TmazeError, match="cannot create files in /proc"):
        check_output_folder("/proc/figs")
    assert check_output_folder(tmp_path / "a" / "b") == str(tmp_path / "a" / "b")
    assert sorted(os.listdir(tmp_path)) == ["f"]  # nothing made, no probe left


def test_an_output_is_probed_where_it_goes(tmp_path):
    with pytest.raises(TmazeError, match="cannot create files in /proc"):
        check_output("/proc/x.npz")
    assert check_output(tmp_path / "new") == str(tmp_path / "new")
    assert os.listdir(tmp_path) == []


def test_outputs_distinct_from_inputs_by_path_link_and_inode(tmp_path):
    a = tmp_path / "a"
    a.write_text("x")
    (tmp_path / "sym").symlink_to(a)
    os.link(a, tmp_path / "hard")
    for same in (a, tmp_path / "sym", tmp_path / "hard", tmp_path / "." / "a"):
        with pytest.raises(TmazeError, match="would overwrite the maze file"):
            check_distinct([("maze file", a)], [("--save file", same)])
    with pytest.raises(TmazeError, match="are one file"):
        check_distinct([], [("--json file", tmp_path / "n"), ("--csv file", tmp_path / "n")])
    check_distinct([("maze file", a)], [("--save file", tmp_path / "b")])


def test_a_file_where_a_folder_should_be_is_named(tmp_path):
    (tmp_path / "f").write_text("x")
    for path in (tmp_path / "f" / "x", tmp_path / "f" / "sub" / "x"):
        with pytest.raises(TmazeError, match=f"{tmp_path / 'f'} is a regular file, not a folder"):
            check_output(path)
        with pytest.raises(TmazeError, match="is a regular file, not a folder"):
            read_regular(path, 10)

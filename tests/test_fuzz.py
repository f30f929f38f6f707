"""Fuzzing the inputs a hostile user controls: maze text, learning options and policy files. Each
either works or ends in one TmazeError line; nothing else escapes (no IndexError, no TypeError)."""

import io
import math
import zipfile

import numpy as np
import pytest
from conftest import DATA
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tmaze.cli import build_parser
from tmaze.cli.common import config_from_args, option_name
from tmaze.core.config import LearnConfig, config_fields, make_config
from tmaze.core.errors import TmazeError
from tmaze.core.maze import Maze, MazeError, loads
from tmaze.learning import policy as policies
from tmaze.learning.policy import Policy

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

MAZE_CHARS = "01#. SGExy\t,\n\r\ufeff\x00é"


@FUZZ
@given(st.one_of(st.binary(max_size=300), st.text(alphabet=MAZE_CHARS, max_size=300)))
def test_maze_parser_returns_a_maze_or_one_line_error(data):
    try:
        maze = loads(data, max_cells=10_000)
    except MazeError as e:
        assert "\n" not in str(e) and str(e).startswith("<string>")
        return
    assert isinstance(maze, Maze)
    assert maze.grid[maze.start] and maze.grid[maze.goal] and maze.start != maze.goal


@FUZZ
@given(st.integers(1, 12), st.integers(1, 12), st.data())
def test_maze_parser_reads_back_any_grid_it_accepts(h, w, data):
    rows = data.draw(
        st.lists(st.text(alphabet="01", min_size=w, max_size=w), min_size=h, max_size=h)
    )
    sep = data.draw(st.sampled_from(["\t", "", " ", ","]))
    end = data.draw(st.sampled_from(["\n", "\r\n"]))
    text = end.join(sep.join(r) for r in rows) + data.draw(st.sampled_from(["", end, end * 3]))
    try:
        maze = loads(text, fmt="paper")
    except MazeError:
        return  # no free start, start on a wall, ...: named, fine
    assert maze.grid.tolist() == [[int(ch) for ch in r] for r in rows]


VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**80), 2**80),
    st.floats(allow_nan=True),
    st.text(max_size=8),
    st.sampled_from(["deadend", "varied", "first", "covered", "trail"]),
    st.lists(st.integers(), max_size=2),
)


@FUZZ
@given(
    st.dictionaries(
        st.sampled_from([*config_fields(), "epsiodes", "time_limit"]), VALUES, max_size=5
    )
)
def test_make_config_accepts_or_names_the_problem(overrides):
    try:
        config = make_config(**overrides)
    except TmazeError as e:
        assert "\n" not in str(e)
        return
    assert isinstance(config, LearnConfig)
    for name in config_fields():
        value = getattr(config, name)
        assert not isinstance(value, float) or math.isfinite(value)


PARSER = build_parser()
OPTION_TEXT = st.one_of(
    st.integers(-(2**70), 2**70).map(str),
    st.floats().map(repr),
    st.sampled_from(["inf", "-inf", "nan", "1e999", "", "0x10", "1_000", "deadend", "x"]),
)


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(config_fields()), OPTION_TEXT), max_size=4))
def test_learning_options_parse_or_exit_2(options):
    argv = ["train", "m.txt"] + [f"{option_name(k)}={v}" for k, v in options]
    try:
        args = PARSER.parse_args(argv)
        config = config_from_args(args)
    except SystemExit as e:
        assert e.code == 2
        return
    except TmazeError as e:
        assert "\n" not in str(e)
        return
    assert isinstance(config, LearnConfig)


# -- policy files ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def maze():
    from tmaze.core.maze import load

    return load(DATA / "maze7x7.txt")


def good_arrays(maze) -> dict:
    """The arrays of a valid (untrained) policy file for `maze`."""
    import json
    from dataclasses import asdict

    from tmaze.core.metrics import initial_mask

    h, w = maze.height, maze.width
    return dict(
        format=np.array(policies.FORMAT),
        version=np.array(policies.VERSION),
        value=np.full((h, w, 4), 2**30, np.int32),
        mask=initial_mask(maze.grid).reshape(h, w),
        exact=np.array(True),
        maze_digest=np.array(maze.digest()),
        config=np.array(json.dumps(asdict(LearnConfig()))),
    )


def npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def load_bytes(tmp_path, data: bytes, maze):
    path = tmp_path / "p.npz"
    path.write_bytes(data)
    return policies.load(path, maze)


def test_a_valid_crafted_file_loads(tmp_path, maze):
    policy = load_bytes(tmp_path, npz_bytes(good_arrays(maze)), maze)
    assert isinstance(policy, Policy) and policy.path(maze, maze.start) == [maze.start]


FIELD_VALUES = st.one_of(
    st.sampled_from(
        [
            np.zeros(3),
            np.zeros((7, 7, 4), np.float32),
            np.zeros((7, 7, 4), np.int64),
            np.zeros((7, 7)),
            np.full((7, 7), 255, np.uint8),
            np.zeros((7, 7, 4), bool),
            np.array("text"),
            np.array(1.5),
            np.array([1, 2, 3]),
            np.array(True),
            np.array(-1),
            np.array("[1, 2]"),
            np.array('{"gamma": "x"}'),
            np.array('{"episodes": -5}'),
            np.array("[" * 100_000),
            np.array('{"agents": 1e999}'),
            np.zeros((0,)),
            np.zeros((7, 7, 4), ">i4"),
            np.zeros((4, 7, 7), np.int32),
        ]
    ),
    st.integers(-(2**40), 2**40).map(np.array),
    st.text(max_size=20).map(np.array),
)


@FUZZ
@given(
    st.dictionaries(
        st.sampled_from(["format", "version", "value", "mask", "exact", "maze_digest", "config"]),
        FIELD_VALUES,
        min_size=1,
        max_size=3,
    ),
    st.sets(st.sampled_from(["value", "mask", "config", "exact"]), max_size=1),
)
def test_crafted_policy_fields_are_checked_before_use(tmp_path_factory, maze, changes, dropped):
    arrays = good_arrays(maze)
    arrays.update(changes)
    for key in dropped:
        arrays.pop(key)
    try:
        policy = load_bytes(tmp_path_factory.mktemp("p"), npz_bytes(arrays), maze)
    except TmazeError as e:
        assert "\n" not in str(e)
        return
    # accepted: it must then be usable
    assert policy.value.shape == (7, 7, 4) and policy.mask.shape == (7, 7)
    path = policy.path(maze, maze.start)
    assert all(maze.grid[c] for c in path)


@FUZZ
@given(st.data())
def test_corrupted_policy_bytes_are_refused_with_one_line(tmp_path_factory, maze, data):
    raw = bytearray(npz_bytes(good_arrays(maze)))
    for _ in range(data.draw(st.integers(1, 8))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(raw)))
    try:
        load_bytes(tmp_path_factory.mktemp("c"), bytes(raw[:cut]), maze)
    except TmazeError as e:
        assert "\n" not in str(e)


def npy_member(shape, dtype, payload: bytes) -> bytes:
    """A .npy header declaring `shape` and `dtype`, followed by `payload` (whatever it says)."""
    buf = io.BytesIO()
    header = {
        "descr": np.lib.format.dtype_to_descr(np.dtype(dtype)),
        "fortran_order": False,
        "shape": shape,
    }
    np.lib.format.write_array_header_1_0(buf, header)
    return buf.getvalue() + payload


def test_a_huge_declared_shape_is_refused_before_decompressing(tmp_path, maze):
    """A header declaring (100000, 100000, 4) is refused from the header alone (no 149 GiB)."""
    arrays = good_arrays(maze)
    arrays.pop("value")
    data = io.BytesIO(npz_bytes(arrays))
    with zipfile.ZipFile(data, "a", zipfile.ZIP_DEFLATED) as z:
        z.writestr("value.npy", npy_member((100_000, 100_000, 4), np.int32, b"\0" * 1024))
    with pytest.raises(TmazeError, match=r"'value' has shape \(100000, 100000, 4\)"):
        load_bytes(tmp_path, data.getvalue(), maze)


def test_a_deflate_bomb_is_not_decompressed(tmp_path, maze):
    """A value member with the right header but 64 MiB of zeros behind it: only the 784 bytes the
    header declares are inflated (reading it all would allocate the 64 MiB)."""
    import tracemalloc

    arrays = good_arrays(maze)
    value = arrays.pop("value")
    data = io.BytesIO(npz_bytes(arrays))
    with zipfile.ZipFile(data, "a", zipfile.ZIP_DEFLATED) as z:
        z.writestr(
            "value.npy", npy_member(value.shape, np.int32, value.tobytes() + bytes(64 << 20))
        )
    path = tmp_path / "bomb.npz"
    path.write_bytes(data.getvalue())
    assert path.stat().st_size < 1 << 20
    tracemalloc.start()
    try:
        policy = policies.load(path, maze)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert policy.value.shape == (7, 7, 4)
    assert peak < 8 << 20


def _with_member_header(data: bytes, flag_bits: int | None = None, method: int | None = None):
    """The zip `data` with every member's general-purpose flags and compression method set in
    both its local and its central header, as a crafted file would have them."""
    import struct

    raw = bytearray(data)
    for signature, flags_at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        at = raw.find(signature)
        while at >= 0:
            if flag_bits is not None:
                old = struct.unpack_from("<H", raw, at + flags_at)[0]
                struct.pack_into("<H", raw, at + flags_at, old | flag_bits)
            if method is not None:
                struct.pack_into("<H", raw, at + flags_at + 2, method)
            at = raw.find(signature, at + 4)
    return bytes(raw)


@pytest.mark.parametrize(
    "crafted, words",
    [
        (dict(flag_bits=0x1), "is encrypted"),
        (dict(method=99), "compression method 99"),
        (dict(method=14), "compression method 14"),  # LZMA: known to zipfile, not to savez
    ],
)
def test_encrypted_or_unknown_compression_members_are_one_line_errors(
    tmp_path, maze, crafted, words
):
    """zipfile raises RuntimeError for an encrypted member and NotImplementedError for an unknown
    method: the loader refuses both from the headers, before opening a member."""
    data = _with_member_header(npz_bytes(good_arrays(maze)), **crafted)
    with pytest.raises(TmazeError, match=words) as e:
        load_bytes(tmp_path, data, maze)
    assert "\n" not in str(e.value) and "p.npz" in str(e.value)


@FUZZ
@given(st.integers(0, 0xFFFF), st.integers(0, 0xFFFF))
def test_any_member_flags_and_method_load_or_give_one_line(tmp_path_factory, maze, flags, method):
    data = _with_member_header(npz_bytes(good_arrays(maze)), flag_bits=flags, method=method)
    try:
        load_bytes(tmp_path_factory.mktemp("z"), data, maze)
    except TmazeError as e:
        assert "\n" not in str(e)

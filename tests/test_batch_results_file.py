"""The results file under hostile input and faults :
someone's file is refused and left untouched, a record missing its newline is kept, only a truly
torn tail is removed (kept beside the file), repairs go through symlinks to the real file, one
writer whatever the name (a symlink, a hard link), strict JSON, report merges and deduplicates.
Ends with fuzz tests."""

import json
import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tmaze import batch
from tmaze.batch.results import ResultsFile, read_contents
from tmaze.cli import main
from tmaze.core.errors import TmazeError
from tmaze.records.record import dumps, parse_json, parse_record

A = b'{"job_id": "a", "status": "ok"}\n'
B = b'{"job_id": "b", "status": "ok"}'


def open_results(path) -> list[str]:
    with ResultsFile(path) as results:
        return [r["job_id"] for r in results.open()]


@pytest.mark.parametrize(
    "content",
    [
        b"my notes, no newline",
        b"my notes\nsecond line\n",
        b"[1, 2, 3]\n",
        b'{"name": "not a job"}\n',
        b"\xff\xfe binary",
    ],
)
def test_a_file_that_is_not_a_results_file_is_refused_and_left_untouched(tmp_path, content):
    path = tmp_path / "notes.txt"
    path.write_bytes(content)
    os.chmod(path, 0o640)
    with pytest.raises(TmazeError, match="not a tmaze results file.*left untouched"):
        open_results(path)
    assert path.read_bytes() == content and (path.stat().st_mode & 0o777) == 0o640
    assert not (tmp_path / ".notes.txt.torn").exists()


def test_a_last_record_without_its_newline_is_kept_and_the_newline_restored(tmp_path):
    path = tmp_path / "r.jsonl"
    path.write_bytes(A + B)
    assert open_results(path) == ["a", "b"]
    assert path.read_bytes() == A + B + b"\n"
    assert not (tmp_path / ".r.jsonl.torn").exists()


def test_a_lone_record_without_its_newline_is_a_results_file(tmp_path):
    path = tmp_path / "r.jsonl"
    path.write_bytes(B)
    assert open_results(path) == ["b"]
    assert path.read_bytes() == B + b"\n"


def test_only_a_torn_tail_is_removed_and_its_bytes_are_kept_beside(tmp_path, capsys):
    path = tmp_path / "r.jsonl"
    torn = b'{"job_id": "c", "sta'
    path.write_bytes(A + torn)
    with ResultsFile(path) as results:
        assert [r["job_id"] for r in results.open()] == ["a"]
        assert any("torn" in note and ".r.jsonl.torn" in note for note in results.notes)
    assert path.read_bytes() == A
    assert (tmp_path / ".r.jsonl.torn").read_bytes() == torn + b"\n"


def test_a_record_of_an_unknown_status_is_refused_as_report_refuses_it(tmp_path):
    """Done ('ok') and to run again ('failed') are the statuses a sweep writes: a record with
    another is not counted as done by batch while report refuses it."""
    path = tmp_path / "r.jsonl"
    content = A + b'{"job_id": "b", "status": "maybe"}\n'
    path.write_bytes(content)
    with pytest.raises(TmazeError, match=r"r.jsonl:2: status must be ok or failed, not 'maybe'"):
        open_results(path)
    assert path.read_bytes() == content


def test_a_torn_first_write_is_torn_not_someone_elses_file(tmp_path):
    path = tmp_path / "r.jsonl"
    path.write_bytes(b'{"job_id": "a", "st')
    assert open_results(path) == []
    assert path.read_bytes() == b""


def test_the_sweep_says_on_stderr_that_it_removed_a_torn_tail(tmp_path):
    from helpers import SPEC, fake_ok, quiet, write_spec

    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    with open(spec.output, "wb") as f:
        f.write(A + b'{"job_id": "x", "ep')
    progress = quiet()
    batch.run_sweep(spec, run_job=fake_ok, progress=progress)
    assert "removed a torn last line" in progress.line.stream.getvalue()


def test_repairs_through_a_symlink_modify_the_target_not_the_link(tmp_path):
    real = tmp_path / "data" / "real.jsonl"
    real.parent.mkdir()
    real.write_bytes(A + b'{"job_id": "c", "sta')
    link = tmp_path / "link.jsonl"
    link.symlink_to(real)
    assert open_results(link) == ["a"]
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert real.read_bytes() == A
    assert (real.parent / ".real.jsonl.torn").exists()  # beside the real file


def test_one_writer_whatever_the_name_symlink_or_relative(tmp_path, monkeypatch):
    """The lock is the real file's, so a second writer through a symlink is refused."""
    real = tmp_path / "r.jsonl"
    link = tmp_path / "link.jsonl"
    link.symlink_to(real)
    monkeypatch.chdir(tmp_path)
    with ResultsFile(real) as first:
        first.open()
        for other in (link, "r.jsonl", "./r.jsonl"):
            with pytest.raises(TmazeError, match="another tmaze batch is writing it"):
                ResultsFile(other).open()


@pytest.mark.parametrize("torn", [b"", b'{"job_id": "c", "sta'], ids=["as-is", "repaired"])
def test_one_writer_through_a_hard_link_too(tmp_path, torn):
    """The lock file is named after one name; the writer also locks the file itself, and after
    a repair (a rename) the new file it appends to."""
    real = tmp_path / "r.jsonl"
    real.write_bytes(A + torn)
    with ResultsFile(real) as first:
        first.open()
        hard = tmp_path / "hard.jsonl"
        os.link(real, hard)
        with pytest.raises(TmazeError, match="another tmaze batch is writing it"):
            ResultsFile(hard).open()
        assert not (tmp_path / ".hard.jsonl.lock").exists()  # the refused writer's, removed
        first.append({"job_id": "d", "status": "ok"})
    assert open_results(hard) == ["a", "d"]


def test_the_status_file_and_the_lock_live_beside_the_real_file(tmp_path):
    from helpers import SPEC, fake_ok, quiet, write_spec

    spec = batch.load_spec(write_spec(tmp_path, SPEC))
    batch.run_sweep(spec, run_job=fake_ok, progress=quiet())
    status = json.loads((tmp_path / "out" / ".results.jsonl.status.json").read_text())
    assert status["state"] == "finished" and status["pid"] == os.getpid()
    assert (tmp_path / "out" / ".results.jsonl.lock").exists()


def test_a_name_at_the_limit_gets_its_lock_and_status_with_shorter_names(tmp_path):
    """`.NAME.lock` and `.NAME.status.json` of a results file whose own name is as long as the
    file system allows: shortened, distinct for names that differ only at the end, and the lock
    still refuses a second writer."""
    from helpers import SPEC, fake_ok, quiet, write_spec

    from tmaze.batch.results import beside, read_status

    stem = "x" * (os.pathconf(tmp_path, "PC_NAME_MAX") - len(".jsonl") - 1)
    path = tmp_path / f"{stem}a.jsonl"
    spec = batch.load_spec(write_spec(tmp_path, SPEC), output=str(path))
    summary = batch.run_sweep(spec, run_job=fake_ok, progress=quiet())
    assert (summary.ran, summary.failed) == (12, 0)
    assert read_status(path)["state"] == "finished"
    lock = beside(path, ".lock")
    assert os.path.exists(lock) and lock != beside(tmp_path / f"{stem}b.jsonl", ".lock")
    with ResultsFile(path) as first:
        first.open()
        with pytest.raises(TmazeError, match="another tmaze batch is writing it"):
            ResultsFile(path).open()


@pytest.mark.parametrize(
    "line, problem",
    [
        (b"[1, 2, 3]", "a record is a JSON object, not int"),
        (b"[[1], 2]", "a record is a JSON object, not list"),
        (b'{"job_id": "a"}\n[1]', "a record is a JSON object, not list"),
        (b"[" * 100_000 + b"]" * 100_000, "nested deeper than"),
        (b'{"a": ' * 100 + b"1" + b"}" * 100, "nested deeper than"),
        (b'{"job_id": "a", "x": NaN}', "NaN is not JSON"),
        (b'{"job_id": "a", "x": -' + b"9" * 5000 + b"}", "line 1: an integer of 5000 digits"),
    ],
    ids=["int", "list", "second-line", "deep-list", "deep-object", "nan", "long-int"],
)
def test_report_refuses_non_objects_and_over_deep_json_with_one_line(
    tmp_path, capsys, line, problem
):
    path = tmp_path / "r.jsonl"
    path.write_bytes(line + b"\n")
    assert main(["report", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("tmaze: error: ") and problem in err
    with pytest.raises(TmazeError, match="not a tmaze results file|a record is a JSON object") as e:
        open_results(path)  # batch too
    assert "\n" not in str(e.value)
    assert path.read_bytes() == line + b"\n"


def test_all_json_written_is_strict():
    with pytest.raises(ValueError):
        dumps({"x": math.inf})
    with pytest.raises(ValueError, match="Infinity is not JSON"):
        parse_json('{"x": Infinity}')
    assert dumps({"b": 1, "a": [1.5]}) == '{"a": [1.5], "b": 1}'


@pytest.mark.slow
def test_report_merges_files_and_counts_a_job_once_with_a_warning(tmp_path, capsys):
    """`report r.jsonl r.jsonl` counts each job once, not twice."""
    from helpers import SPEC, quiet, write_spec

    spec = batch.load_spec(write_spec(tmp_path, SPEC.replace("repeats = 2", "repeats = 1")))
    batch.run_sweep(spec, progress=quiet())
    out = spec.output
    assert main(["report", out, "--no-plot"]) == 0
    once = capsys.readouterr()
    assert "duplicate" not in once.err
    assert main(["report", out, out, "--no-plot"]) == 0
    twice = capsys.readouterr()
    assert twice.out == once.out
    assert f"ignored {len(spec.jobs)} duplicate records of the same job_id" in twice.err
    records, failed, notes = batch.read_report([out, out])
    assert len(records) == len(spec.jobs) and not failed


def test_a_finished_record_wins_over_a_failed_one_of_the_same_job(tmp_path):
    from helpers import SPEC, quiet, write_spec

    spec = batch.load_spec(write_spec(tmp_path, SPEC.replace("repeats = 2", "repeats = 1")))
    batch.run_sweep(spec, progress=quiet())
    ok = [json.loads(x) for x in open(spec.output)]
    failed = tmp_path / "failed.jsonl"
    failed.write_text("".join(dumps(dict(r, status="failed", error="x")) + "\n" for r in ok))
    records, failures, notes = batch.read_report([failed, spec.output])
    assert len(records) == len(ok) and failures == []
    assert any("duplicate" in n for n in notes)


# --------------------------------------------------------------------------------------------------
# Fuzz: whatever bytes a results file holds, opening it either refuses it untouched with a
# TmazeError or keeps exactly its whole records; never a traceback.

record_lines = st.dictionaries(
    st.sampled_from(["job_id", "status", "x"]),
    st.one_of(st.text(max_size=5), st.integers(), st.none()),
    max_size=3,
).map(lambda d: dumps(d).encode() + b"\n")
chunks = st.lists(
    st.one_of(
        record_lines,
        st.binary(max_size=30),
        st.sampled_from([b"\n", b"\0" * 8, b"{", b'{"job_id": "q"}']),
    ),
    max_size=6,
)


@pytest.mark.slow
@settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(parts=chunks)
def test_fuzz_opening_any_results_file(tmp_path, parts):
    path = tmp_path / "fuzz.jsonl"
    data = b"".join(parts)
    path.write_bytes(data)
    for leftover in tmp_path.glob(".fuzz.jsonl.*"):
        leftover.unlink()
    try:
        contents = read_contents(path)
    except TmazeError as e:
        assert "\n" not in str(e)
        with pytest.raises(TmazeError):
            open_results(path)
        assert path.read_bytes() == data  # refused: untouched
        return
    ids = open_results(path)
    assert ids == [r["job_id"] for r in contents.records]
    after = path.read_bytes()
    repaired = bool(contents.torn) or contents.unterminated
    assert after == (contents.kept if repaired else data)
    assert [parse_record(x, "x")["job_id"] for x in after.splitlines() if x.strip()] == ids
    torn = tmp_path / ".fuzz.jsonl.torn"
    assert torn.exists() == bool(contents.torn)
    if contents.torn:
        assert torn.read_bytes() == contents.torn + b"\n"

    # Nothing of the user's is lost: what was kept plus what was set aside is all that was there
    # (up to blank lines and the restored newline).
    def visible(b):
        return sorted(b"".join(b.split()))  # whitespace aside

    assert visible(after + contents.torn) == visible(data) or not repaired

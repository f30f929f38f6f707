"""The report functions as the Python API gives them (`tmaze.render_tables`, ...): the caller's
records are checked first (a list of dicts, each following the record schema), so a bad record is
one TmazeError naming it, not an AttributeError or KeyError from inside a table. The CLI reads
records through the results files' validation and calls tmaze.records.report directly."""

from tmaze.core.args import records_arg
from tmaze.core.errors import TmazeError
from tmaze.records import report
from tmaze.records.record import RecordError, validate_record


def checked_records(where: str, records) -> list[dict]:
    """`records` as a list of valid records; TmazeError "WHERE: records[i]: problem" otherwise."""
    records = records_arg(where, records)
    for i, record in enumerate(records):
        try:
            validate_record(record)
        except RecordError as e:
            raise TmazeError(f"{where}: records[{i}]: {e}") from None
    return records


def render_tables(records) -> str:
    """The tables of `tmaze bench` as text, from records alone: one block per experiment, the
    learning time (median ±half range, s), coverage % where the experiment has it, episodes,
    moves/s, solved and optimal. The records are checked first (TmazeError naming the first bad
    one)."""
    return report.render_tables(checked_records("render_tables", records))


def render_plots(records, width=72, height=18, color=False, log=False) -> str:
    """Terminal plots of learning time (and coverage) against maze size per variant, from
    records alone; `log` puts time on a log scale, `color` adds ANSI colours. The records are
    checked first (TmazeError naming the first bad one)."""
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, int) or isinstance(value, bool) or not 10 <= value <= 1000:
            raise TmazeError(f"render_plots: {name} must be an integer 10..1000, not {value!r}")
    records = checked_records("render_plots", records)
    return report.render_plots(records, width, height, bool(color), bool(log))


def table_rows(records) -> list[dict]:
    """The tables' data as plain dicts, one per (experiment, row, variant, impl): runs, learning
    time (median, min, max), coverage, episodes, moves/s, solved and optimal counts. The records
    are checked first (TmazeError naming the first bad one)."""
    return report.table_rows(checked_records("table_rows", records))

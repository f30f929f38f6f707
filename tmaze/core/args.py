"""Checks of the Python API's arguments: each returns the value, or raises TmazeTypeError (a
TypeError) for the wrong type or TmazeError (a ValueError) for a wrong value, with one line naming
the function and the argument. Never a bare AttributeError, KeyError or IndexError from deep
inside for a caller's mistake."""

import math
import numbers
import os

from tmaze.core.errors import TmazeError, TmazeTypeError


def path_arg(where: str, name: str, value) -> str:
    """A file path: str or os.PathLike (of str)."""
    if isinstance(value, (str, os.PathLike)):
        path = os.fspath(value)
        if isinstance(path, str):
            if "\0" in path:  # the OS would refuse it with a bare ValueError
                raise TmazeError(f"{where}: {name} holds a NUL character: {path!r}")
            return path
    raise TmazeTypeError(f"{where}: {name} must be a file path, not {type(value).__name__}")


def int_arg(where: str, name: str, value, lo: int, hi: int | None = None) -> int:
    """An int (numpy's too; not a bool, not a float) in lo..hi."""
    if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        raise TmazeTypeError(f"{where}: {name} must be an integer, not {value!r}")
    if value < lo or (hi is not None and value > hi):
        bound = f"{lo}..{hi}" if hi is not None else f">= {lo}"
        raise TmazeError(f"{where}: {name} must be {bound}, not {value}")
    return int(value)


def number_arg(where: str, name: str, value, positive: bool = False) -> float:
    """A finite real number (numpy's too; not a bool), > 0 when `positive`, as a float."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise TmazeTypeError(f"{where}: {name} must be a number, not {value!r}")
    if not math.isfinite(value):
        raise TmazeError(f"{where}: {name} must be a finite number, not {value!r}")
    if positive and not value > 0:
        raise TmazeError(f"{where}: {name} must be > 0, not {value!r}")
    return float(value)


def choice_arg(where: str, name: str, value, choices, allow_none: bool = False):
    """One of `choices` (strings), or None when `allow_none`."""
    if value is None and allow_none:
        return None
    if not isinstance(value, str) or value not in choices:
        raise TmazeError(
            f"{where}: {name} must be one of {', '.join(map(str, choices))}, not {value!r}"
        )
    return value


def instance_arg(where: str, name: str, value, kind: type, what: str):
    """An instance of `kind` (`what` names it in the message)."""
    if not isinstance(value, kind):
        raise TmazeTypeError(f"{where}: {name} must be {what}, not {type(value).__name__}")
    return value


def records_arg(where: str, records) -> list[dict]:
    """A list (or other iterable, not a str or a dict) of record dicts."""
    if isinstance(records, (str, bytes, dict)) or not hasattr(records, "__iter__"):
        raise TmazeTypeError(
            f"{where}: records must be a list of record dicts, not {type(records).__name__}"
        )
    records = list(records)
    for i, record in enumerate(records):
        if not isinstance(record, dict):
            raise TmazeTypeError(
                f"{where}: records[{i}] must be a record dict, not {type(record).__name__}"
            )
    return records

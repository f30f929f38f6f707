"""The maze sizes of an experiment: read from text (`--sizes 7:77:10`) or checked from a list
(the Python API's `sizes=`), each within the cell bound of tmaze.core.limits before anything is
built."""

import itertools
import numbers

from tmaze.core.errors import TmazeError, TmazeTypeError
from tmaze.core.generate import MIN_SIZE
from tmaze.core.limits import DEFAULT_MAX_CELLS, MAX_RUNS
from tmaze.core.maze import check_size


def parse_sizes(text: str) -> list[int]:
    """`A:B` (every size A..B), `A:B:STEP`, or a list `7,11,21`; sizes >= 5. TmazeError
    otherwise."""
    text = text.strip()
    form = "expected A:B, A:B:STEP or a list like 7,11,21"
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) not in (2, 3) or not all(p.strip() for p in parts):
                raise ValueError
            a, b = int(parts[0]), int(parts[1])
            step = int(parts[2]) if len(parts) == 3 else 1
            if step < 1:
                raise TmazeError(f"sizes {text!r}: STEP must be >= 1")
            if a > b:
                raise TmazeError(f"sizes {text!r}: the range is empty (A must be <= B)")
            check_size(b, b)  # before the list is made: 7:10**12 must not allocate
            sizes = list(range(a, b + 1, step))
        else:
            if not text or not all(p.strip() for p in text.split(",")):
                raise ValueError
            sizes = [int(p) for p in text.split(",")]
    except TmazeError:
        raise
    except ValueError:
        raise TmazeError(f"bad sizes {text!r}: {form}") from None
    check_size(max(sizes), max(sizes))
    small = [s for s in sizes if s < MIN_SIZE]
    if small:
        raise TmazeError(
            f"sizes {text!r}: mazes are at least {MIN_SIZE}x{MIN_SIZE} (got {small[0]})"
        )
    return sizes


def integer(value) -> bool:
    """An int (numpy's too), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def check_sizes(sizes, max_cells: int = DEFAULT_MAX_CELLS) -> list[int] | None:
    """`sizes` (None: the experiment's own; a text as parse_sizes reads; or integers) as a list
    of ints, each >= 5 and within the cell bound (tmaze.core.limits); TmazeError otherwise."""
    if sizes is None:
        return None
    if isinstance(sizes, str):
        return parse_sizes(sizes)
    if isinstance(sizes, numbers.Integral):
        sizes = [sizes]
    try:
        sizes = list(itertools.islice(iter(sizes), MAX_RUNS + 1))
    except TypeError:
        raise TmazeTypeError(f"sizes must be a list of integers, not {sizes!r}") from None
    if not sizes:
        raise TmazeError("sizes is empty")
    if len(sizes) > MAX_RUNS:
        raise TmazeError(f"more than {MAX_RUNS} sizes (tmaze.core.limits.MAX_RUNS)")
    for size in sizes:
        if not integer(size):
            raise TmazeTypeError(f"sizes must be integers, not {size!r}")
        if size < MIN_SIZE:
            raise TmazeError(f"sizes: mazes are at least {MIN_SIZE}x{MIN_SIZE} (got {size})")
        check_size(int(size), int(size), max_cells)
    return [int(s) for s in sizes]

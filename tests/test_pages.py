"""tmaze.engine.pages maps a big array's pages in a background thread and never changes what they
hold, even while other threads write them."""

import sys

import numpy as np
import pytest

from tmaze.engine import pages

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux's madvise")


def resident_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * pages.PAGE


@linux
def test_a_new_zero_arrays_pages_are_mapped_and_stay_zero():
    n = pages.MIN_BYTES // 4
    before = resident_bytes()
    value = np.zeros(n, np.int32)  # calloc: fresh pages, mapped only when written
    assert resident_bytes() - before < pages.MIN_BYTES // 4
    thread = pages.populate(value)
    assert thread is not None
    thread.join(60)
    assert not thread.is_alive()
    assert resident_bytes() - before > pages.MIN_BYTES * 3 // 4
    assert not value.any()


@linux
def test_writes_during_the_mapping_are_kept():
    value = np.zeros(pages.MIN_BYTES // 4 * 2, np.int32)
    thread = pages.populate(value)
    value[::1024] = np.arange(value[::1024].size, dtype=np.int32) + 1  # beside the thread
    thread.join(60)
    expected = np.zeros_like(value)
    expected[::1024] = np.arange(expected[::1024].size, dtype=np.int32) + 1
    assert np.array_equal(value, expected)


def test_small_arrays_are_left_to_their_writers():
    assert pages.populate(np.zeros(pages.MIN_BYTES // 8 - 1)) is None

"""`python -m tmaze`: the same as the `tmaze` console script."""

from tmaze.cli import entry

entry()

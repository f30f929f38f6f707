"""`python -m tmaze.cli`: the same as the `tmaze` console script."""

from tmaze.__main__ import main

main()

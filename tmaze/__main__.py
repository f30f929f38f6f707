"""`python -m tmaze` and the `tmaze` console script (pyproject.toml's project.scripts)."""

import sys


def main() -> None:
    """Run the command line. A Ctrl-C while its modules load (numpy's import, say) ends as one
    later does: one line, exit 130, no traceback."""
    try:
        from tmaze.cli import entry
    except KeyboardInterrupt:
        sys.stderr.write("tmaze: interrupted\n")
        raise SystemExit(130) from None
    entry()


if __name__ == "__main__":
    main()

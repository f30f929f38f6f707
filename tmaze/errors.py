"""The one exception type for bad input: the CLI turns it into `tmaze: error: ...` and exit 2."""


class TmazeError(Exception):
    """A user-facing problem (bad file, impossible option). Its message is one line, shown as is."""

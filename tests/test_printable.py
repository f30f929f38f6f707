"""Printing strings from files: control characters escaped (tmaze's own colours kept), newlines
escaped in one-line messages, characters a stream cannot encode replaced by ASCII stand-ins."""

import io

from tmaze.cli.safe_streams import SafeStream
from tmaze.core.printable import encodable, escape_controls, one_line


def test_screen_changing_sequences_are_escaped_and_colours_kept():
    assert escape_controls("\x1b[2Jx") == "\\x1b[2Jx"
    assert escape_controls("\x1b]0;title\x07") == "\\x1b]0;title\\x07"
    assert escape_controls("\x9b2J \u202eabc \x7f") == "\\x9b2J \\u202eabc \\x7f"
    assert escape_controls("\x1b[1;33m*\x1b[0m \r\x1b[2Kbar\ttab\n") == (
        "\x1b[1;33m*\x1b[0m \r\x1b[2Kbar\ttab\n"
    )
    assert one_line("a\nb\rc\x1b[Hd") == "a\\nb\\rc\\x1b[Hd"


def test_what_an_encoding_cannot_hold_gets_an_ascii_stand_in():
    assert encodable("1.0 ±0.1 ×2 ─│┌ ⠿", "ascii") == "1.0 +-0.1 x2 -|+ ."
    assert encodable("café", "ascii") == "cafe"
    assert encodable("±", "utf-8") == "±"


def test_a_safe_stream_writes_escaped_encodable_text():
    raw = io.TextIOWrapper(io.BytesIO(), encoding="ascii")
    stream = SafeStream(raw)
    assert stream.write("±\x1b[2J\n") == 6
    stream.flush()
    assert raw.buffer.getvalue() == b"+-\\x1b[2J\n"
    assert stream.encoding == "ascii"  # everything else is the wrapped stream's

"""Text from files made safe to print: control characters escaped, any stream encoding served.

Strings from files (a maze's file name, a record's variant, a spec's name) reach the terminal in
tables, summaries and error lines. A record string holding ESC[2J must not clear the user's
screen, and a newline inside an error message must not make it two lines. `escape_controls`
escapes the control characters (C0 but tab, newline and carriage return; DEL; C1; the Unicode line
separators and bidirectional overrides) as `\\xNN` or `\\uNNNN`, keeping only tmaze's own colour and
line-clearing sequences (`ESC [ digits m`, `ESC [ digits K`), which cannot move the cursor or
clear the screen; `one_line` escapes newlines too. `encodable` replaces what a stream's encoding
cannot hold (`PYTHONIOENCODING=ascii`) by an ASCII stand-in (`±` as `+-`, box drawing as `+`,
`-`, `|`), else `?`.
"""

import re
import unicodedata

_KEPT_OR_CONTROL = re.compile(
    r"(\x1b\[[0-9;:]*[mK])|[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]"
)

ASCII_STAND_INS = {
    "±": "+-",
    "×": "x",
    "·": ".",
    "…": "...",
    "–": "-",
    "—": "-",
    "→": "->",
    "←": "<-",
    "≈": "~",
    "≤": "<=",
    "≥": ">=",
    "µ": "u",
    "°": "deg",
    "•": "*",
    "▀": "#",
    "▄": "#",
    "█": "#",
    "░": ".",
}


_PRINTABLE_ASCII = bytes(range(32, 127)) + b"\t\n\r"


def escape_controls(text: str) -> str:
    """`text` with its control characters escaped (see the module docstring); tmaze's colour
    sequences kept."""
    if text.isascii() and not text.encode("ascii").translate(None, _PRINTABLE_ASCII):
        return text  # the common case, at memory speed (a 32 MB maze on stdout)

    def one(m: re.Match) -> str:
        if m.group(1):
            return m.group(1)
        code = ord(m.group())
        return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"

    return _KEPT_OR_CONTROL.sub(one, text)


def one_line(text: str) -> str:
    """`text` as one printable line: newlines and every other control character escaped."""
    return escape_controls(str(text).replace("\r", "\\r").replace("\n", "\\n"))


def _stand_in(ch: str) -> str:
    if ch in ASCII_STAND_INS:
        return ASCII_STAND_INS[ch]
    name = unicodedata.name(ch, "")
    if name.startswith("BOX DRAWINGS"):
        return "-" if "HORIZONTAL" in name else "|" if "VERTICAL" in name else "+"
    if name.startswith("BRAILLE PATTERN"):
        return "." if ch != "\u2800" else " "
    plain = unicodedata.normalize("NFKD", ch).encode("ascii", "ignore").decode()
    return plain or "?"


def encodable(text: str, encoding: str) -> str:
    """`text` with the characters `encoding` cannot hold replaced by ASCII stand-ins."""
    if text.isascii():
        return text
    try:
        text.encode(encoding)
        return text
    except UnicodeEncodeError:
        pass
    except LookupError:
        return text
    out = []
    for ch in text:
        try:
            ch.encode(encoding)
            out.append(ch)
        except UnicodeEncodeError:
            out.append(_stand_in(ch))
    return "".join(out)

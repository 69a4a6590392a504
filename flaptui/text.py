"""Text from a session or a user, made safe to show: `printable` and `one_line`.

A session name, a string value, a key, a path or a message quoting one may
hold control characters: ESC sequences that clear the screen, retitle the
terminal or fake output; C1 controls (``\\x9b`` is CSI on some terminals);
bidirectional overrides that reorder what is shown; lone surrogates that no
encoder accepts.  `printable` shows each of them as a Python escape
(``\\x1b``, ``\\u202e``, ``\\udc80``) and leaves every other character as it is.
Both faces and the report use it; rich markup is switched off separately
(the CLI's consoles print without markup or emoji).
"""

from __future__ import annotations

import re
from typing import Any

#: C0 controls, DEL, C1 controls, bidirectional overrides and isolates, lone surrogates.
_UNSAFE = re.compile(
    "[\x00-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069\ud800-\udfff]"
)
#: The same, but keeping line breaks and tabs (multi-line text: a figure, a document).
_UNSAFE_KEEP_LINES = re.compile(
    "[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069\ud800-\udfff]"
)


def _escape(match: re.Match[str]) -> str:
    code = ord(match.group())
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def printable(value: Any, *, lines: bool = False) -> str:
    """``str(value)`` with every control character shown as an escape.

    With ``lines``, line breaks and tabs are kept (a figure, a document);
    otherwise they are escaped too, so the text stays on one line.
    """
    return (_UNSAFE_KEEP_LINES if lines else _UNSAFE).sub(_escape, _text(value))


def _text(value: Any) -> str:
    if isinstance(value, str):
        return value
    try:
        return str(value)
    except ValueError:  # an integer of more digits than Python prints
        return f"(a {type(value).__name__} too long to show)"


def one_line(value: Any) -> str:
    """A message on one line: its lines joined by spaces, then `printable`."""
    text = _text(value)
    return printable(" ".join(part.strip() for part in text.splitlines() if part.strip()))


__all__ = ["one_line", "printable"]

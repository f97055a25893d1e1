"""Errors that carry the file, the key and what was expected."""

from __future__ import annotations

import reprlib

__all__ = ["ECHO_LIMIT", "MESSAGE_LIMIT", "InputError", "SceneError", "echo"]

#: Most characters of a value echoed in an error message.
ECHO_LIMIT = 200
#: Most characters of a whole error message (file, key, expectation and echoed value).
MESSAGE_LIMIT = 600

_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 8
_repr.maxstring = ECHO_LIMIT
_repr.maxother = ECHO_LIMIT
_repr.maxlong = 40


def _shorten(text: str, limit: int) -> str:
    text = " ".join(text.split())  # one line, whatever the value holds
    return text if len(text) <= limit else text[: limit - 1] + "…"


def echo(value: object, limit: int = ECHO_LIMIT) -> str:
    """``repr(value)`` on one line, at most ``limit`` characters: bounded in depth and
    length, so a 100,000-deep list or an integer of 10,000 digits echoes in microseconds
    (``repr`` of either would recurse or refuse)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"<an integer of about {int(value.bit_length() * 0.30103) + 1} digits>"
    try:
        text = _repr.repr(value)
    except (RecursionError, ValueError):  # pragma: no cover - reprlib bounds the depth
        text = f"<a {type(value).__name__}>"
    return _shorten(text, limit)


class InputError(ValueError):
    """Bad user input. The CLI reports it on one line and exits with code 2.

    The message is folded to one line and cut to :data:`MESSAGE_LIMIT` characters.
    """

    def __init__(self, message: object = ""):
        super().__init__(_shorten(str(message), MESSAGE_LIMIT))


class SceneError(InputError):
    """A scene file is invalid.

    Attributes:
        file: path of the scene (or data) file that is wrong.
        key: dotted key inside that file, e.g. ``terrain.spacing``; empty for the whole file.
        expected: what a valid value looks like.
    """

    def __init__(self, file: str, key: str, expected: str, got: object = None):
        self.file = str(file)
        self.key = key
        self.expected = expected
        self.got = got
        where = f"{_shorten(self.file, 300)}: {key}" if key else _shorten(self.file, 300)
        msg = f"{where}: expected {expected}"
        if got is not None:
            msg += f", got {echo(got)}"
        super().__init__(msg)

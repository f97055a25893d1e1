"""Errors that carry the file, the key and what was expected."""

from __future__ import annotations

__all__ = ["InputError", "SceneError"]


class InputError(ValueError):
    """Bad user input. The CLI reports it on one line and exits with code 2."""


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
        where = f"{self.file}: {key}" if key else self.file
        msg = f"{where}: expected {expected}"
        if got is not None:
            msg += f", got {got!r}"
        super().__init__(msg)

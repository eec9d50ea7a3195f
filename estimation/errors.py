"""Errors shared by every package of the project.

A small hierarchy on builtins: callers can catch ``ValueError`` or the specific class.
Messages name the field, the value and what was expected.
"""

from __future__ import annotations

import enum
import reprlib

__all__ = ["ConfigError", "HapticsError"]

def _shown() -> reprlib.Repr:
    """How a value is shown in a message: in full up to a few hundred characters (a path, a word,
    a number), shortened past that (a string of 100 000 characters, an array of 10 000 numbers)."""
    shown = reprlib.Repr()
    shown.maxlevel = 3
    shown.maxtuple = shown.maxlist = shown.maxarray = shown.maxdict = shown.maxset = shown.maxfrozenset = 8
    shown.maxdeque = 8
    shown.maxstring = shown.maxother = 240
    shown.maxlong = 100
    return shown


_SHOWN = _shown()


def _one_line(key: str) -> str:
    """``key`` as a message shows it: each character that does not print (a line break in a key read
    from a file) as its escape, and shortened past a few hundred characters, as a value is."""
    key = "".join(c if c.isprintable() else repr(c)[1:-1] for c in key)
    return key if len(key) <= _SHOWN.maxstring else f"{key[:120]}...{key[-60:]}"


class HapticsError(Exception):
    """Base class of every error this project raises on purpose."""


class ConfigError(HapticsError, ValueError):
    """A parameter or configuration value is missing, unknown or impossible.

    Parameters
    ----------
    key : str
        Dotted name of the offending field, e.g. ``"motor.resistance_ohm"`` (a key read from a file
        is shown on one line: a character that does not print as its escape).
    value : object
        The value that was given (``None`` for a missing key); a mode's enum member is shown as
        its word, as the user wrote it, and a value longer than a few hundred characters shortened
        (``'xxx...xxx'``), so that the message stays one readable line.
    expected : str
        What would have been accepted, in words.
    """

    def __init__(self, key: str, value: object, expected: str) -> None:
        self.key = key
        self.value = value
        self.expected = expected
        shown = value.value if isinstance(value, enum.Enum) else value
        super().__init__(f"{_one_line(key)} = {_SHOWN.repr(shown)}: expected {expected}")

    def with_prefix(self, prefix: str) -> ConfigError:
        """The same error with ``prefix`` put before its key (``motor`` + ``R`` -> ``motor.R``)."""
        return ConfigError(f"{prefix}.{self.key}", self.value, self.expected)

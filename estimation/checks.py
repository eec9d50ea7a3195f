"""Checks of parameter values, used by the frozen parameter dataclasses of every package.

Each check raises :class:`~estimation.errors.ConfigError` naming the field, the value and
the expectation. They run once, at construction, never inside the 1 kHz loop.
"""

from __future__ import annotations

import math

from estimation.errors import ConfigError

__all__ = ["between", "finite", "integer_at_least", "integer_between", "magnitude_between", "non_negative", "nonzero",
           "positive"]


def finite(key: str, value: object) -> float:
    """``value`` as a float, which must be a finite real number (bools are refused)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(key, value, "a real number")
    if not math.isfinite(value):
        raise ConfigError(key, value, "a finite number")
    return float(value)


def positive(key: str, value: object) -> float:
    """A finite number > 0."""
    v = finite(key, value)
    if v <= 0.0:
        raise ConfigError(key, value, "a number > 0")
    return v


def non_negative(key: str, value: object) -> float:
    """A finite number >= 0."""
    v = finite(key, value)
    if v < 0.0:
        raise ConfigError(key, value, "a number >= 0")
    return v


def nonzero(key: str, value: object) -> float:
    """A finite number != 0."""
    v = finite(key, value)
    if v == 0.0:
        raise ConfigError(key, value, "a nonzero number")
    return v


#: The longest window an estimator may keep, samples (10 s at 1 kHz).
MAX_WINDOW = 10_000

#: The range of a noise's density or rms value, in any unit: wide enough for any sensor or process,
#: narrow enough that its square, and the covariances and gains made from it, stay finite numbers.
NOISE_RANGE = (1e-30, 1e30)


def between(key: str, value: object, minimum: float, maximum: float, why: str) -> float:
    """A finite number from ``minimum`` to ``maximum``; ``why`` says what the range is, for the
    error (what keeps the quantities derived from it finite)."""
    v = finite(key, value)
    if not minimum <= v <= maximum:
        raise ConfigError(key, value, f"a value from {minimum:g} to {maximum:g} ({why})")
    return v


def magnitude_between(key: str, value: object, minimum: float, maximum: float, why: str) -> float:
    """A finite number of either sign whose magnitude is from ``minimum`` to ``maximum`` (a gain
    that may be negative); ``why`` as for :func:`between`."""
    v = finite(key, value)
    if not minimum <= abs(v) <= maximum:
        raise ConfigError(key, value, f"a value from {minimum:g} to {maximum:g}, or from -{maximum:g} to -{minimum:g} "
                                      f"({why})")
    return v


def integer_between(key: str, value: object, minimum: int, maximum: int, why: str) -> int:
    """An integer from ``minimum`` to ``maximum``; ``why`` says what the upper limit protects."""
    integer_at_least(key, value, minimum)
    if value > maximum:  # type: ignore[operator]
        raise ConfigError(key, value, f"an integer from {minimum} to {maximum} ({why})")
    return value  # type: ignore[return-value]


def integer_at_least(key: str, value: object, minimum: int) -> int:
    """An integer >= ``minimum`` (bools and floats are refused)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(key, value, f"an integer >= {minimum}")
    if value < minimum:
        raise ConfigError(key, value, f"an integer >= {minimum}")
    return value

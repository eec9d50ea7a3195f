"""What the estimators believe of the motor, and estimators as labelled variants.

Every estimator is built on an :class:`~estimation.EstimatorSetup`: the tick, the encoder and
the *believed* motor model, R, L, K and the inertia at the motor shaft. By default the
estimators believe the plant's own model. :class:`ModelBeliefs` sets each constant apart, as a
value in the unit of its key or as a factor of the plant's, the string ``"1.15x"`` (TOML table
``[estimators.model]``, command-line option ``--believe``)::

    [estimators.model]
    resistance_ohm = "1.15x"        # R believed 15 % high, whatever the motor's R
    torque_constant_NmA = 0.0302    # K believed to be 30.2 mN m/A

A factor follows the plant (a preset's or a ``[motor]`` section's R), a value does not. The
short names ``R``, ``L``, ``K`` and ``J`` stand for the four keys on the command line
(:func:`parse_believe`).

An :class:`EstimatorVariant` is an estimator as an experiment runs it: a label, a registered
estimator, its parameters and the beliefs it changes (table ``[estimators.variants.LABEL]``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Protocol

from estimation import Estimator, EstimatorSetup, checks, make_estimator
from estimation.errors import ConfigError
from estimation.registry import EstimatorParams
from haptics.device.motor import RANGES

__all__ = ["PLANT", "SHORT_NAMES", "Belief", "EstimatorVariant", "ModelBeliefs", "describe_beliefs", "parse_believe"]


@dataclass(frozen=True)
class Belief:
    """One believed constant: ``value`` times the plant's (``relative``), or ``value`` itself."""

    value: float
    relative: bool = True

    def of(self, plant: float) -> float:
        """The believed constant, the plant's being ``plant``."""
        return self.value * plant if self.relative else self.value

    def spelled(self) -> str | float:
        """As a TOML file or a recording spells it: ``"1.15x"`` or the value."""
        return f"{self.value:g}x" if self.relative else self.value


#: The plant's own constant.
PLANT = Belief(1.0)

#: The range of an absolute believed value, by key (those of :class:`~estimation.EstimatorSetup`): the
#: motor's (:data:`haptics.device.motor.RANGES`; an inductance of 0 too, and a torque constant of
#: either sign), and for the inertia at the motor shaft the rotor's and what a handle and a hand
#: within their ranges reflect through the smallest ratio (2e7 kg m^2).
_RANGES: dict[str, tuple[float, float]] = {
    "resistance_ohm": RANGES["resistance_ohm"],
    "inductance_H": RANGES["inductance_H"],
    "torque_constant_NmA": RANGES["torque_constant_NmA"],
    "inertia_kgm2": (1e-12, 1e8),
}
#: The range of a factor of the plant's.
_FACTORS = (1e-3, 1e3)
_UNITS = {"resistance_ohm": "ohm", "inductance_H": "H", "torque_constant_NmA": "N m/A", "inertia_kgm2": "kg m^2"}
#: The command line's short names of the keys.
SHORT_NAMES = {"R": "resistance_ohm", "L": "inductance_H", "K": "torque_constant_NmA", "J": "inertia_kgm2"}


def _belief(key: str, raw: object) -> Belief:
    """``raw`` (a number, or a string ``"Fx"``) as the belief of ``key``, within its range
    (:data:`_RANGES`, :data:`_FACTORS`): every quantity an estimator derives from it stays finite."""
    if isinstance(raw, Belief):
        return raw
    low, high = _RANGES[key]
    if isinstance(raw, str):
        factor = math.nan
        if raw.strip().endswith("x"):
            with contextlib.suppress(ValueError):
                factor = float(raw.strip()[:-1])
        if not _FACTORS[0] <= factor <= _FACTORS[1]:
            raise ConfigError(key, raw, f"a value in {_UNITS[key]} from {low:g} to {high:g}, or a factor from "
                                        f'{_FACTORS[0]:g} to {_FACTORS[1]:g} of the plant\'s such as "1.15x"')
        return Belief(factor)
    why = f"a believed motor's, in {_UNITS[key]}"
    if key == "inductance_H" and checks.finite(key, raw) == 0.0:  # no electrical dynamics
        return Belief(0.0, relative=False)
    if key == "torque_constant_NmA":
        return Belief(checks.magnitude_between(key, raw, low, high, why), relative=False)
    return Belief(checks.between(key, raw, low, high, why), relative=False)


def _beliefs(table: Mapping[str, object]) -> dict[str, Belief]:
    """The beliefs ``table`` gives, each checked, its errors naming its key."""
    if not isinstance(table, Mapping):
        raise ConfigError("model", table, "a table of believed constants")
    for key in table:
        if key not in _RANGES:
            raise ConfigError(key, table[key], f"no such key; the believed model takes {', '.join(_RANGES)}")
    return {key: _belief(key, raw) for key, raw in table.items()}


@dataclass(frozen=True, kw_only=True)
class ModelBeliefs:
    """The motor model the estimators believe, each constant a :class:`Belief` (default: the
    plant's own). Built from a table by :meth:`replaced`."""

    resistance_ohm: Belief = PLANT
    inductance_H: Belief = PLANT
    torque_constant_NmA: Belief = PLANT
    inertia_kgm2: Belief = PLANT

    def __post_init__(self) -> None:
        for f in fields(self):
            if not isinstance(getattr(self, f.name), Belief):
                raise ConfigError(f.name, getattr(self, f.name), "a Belief")

    def replaced(self, table: Mapping[str, object]) -> ModelBeliefs:
        """A copy with the constants ``table`` gives (a number, a ``"1.15x"`` string or a
        :class:`Belief`, by key) replaced; errors name the key."""
        return dataclasses.replace(self, **_beliefs(table))

    def apply(self, plant: EstimatorSetup) -> EstimatorSetup:
        """``plant`` (the plant's true set-up) with these beliefs in place of its constants."""
        return dataclasses.replace(plant, **{key: getattr(self, key).of(getattr(plant, key)) for key in _RANGES})

    def table(self) -> dict[str, str | float]:
        """Each constant as a TOML file spells it (:meth:`Belief.spelled`), by key."""
        return {key: getattr(self, key).spelled() for key in _RANGES}


def describe_beliefs(believed: EstimatorSetup, plant: EstimatorSetup) -> str:
    """How far ``believed`` is from ``plant``, in words (``"R 15 % high, K 5 % low"``); ``""``
    for the plant's own model."""
    words = []
    for short, key in SHORT_NAMES.items():
        b, p = getattr(believed, key), getattr(plant, key)
        if p != 0 and abs(b / p - 1.0) > 1e-9:
            pct = 100.0 * (b / p - 1.0)
            words.append(f"{short} {abs(pct):.3g} % {'high' if pct > 0 else 'low'}")
        elif p == 0 and b != 0:
            words.append(f"{short} {b:g} (the motor's 0)")
    return ", ".join(words)


def parse_believe(text: str) -> dict[str, str | float]:
    """The command line's ``KEY=VALUE[,KEY=VALUE...]`` as a beliefs table: KEY a key of
    :class:`ModelBeliefs` or its short name (``R``, ``L``, ``K``, ``J``), VALUE a number (the
    believed value in the key's unit) or a factor of the plant's, ``1.15x``.

    Raises
    ------
    ConfigError
        (key ``believe``) for a malformed item or an unknown key; a bad value is refused by
        :meth:`ModelBeliefs.replaced`, naming its key.
    """
    table: dict[str, str | float] = {}
    for item in (x.strip() for x in text.split(",")):
        name, sep, value = item.partition("=")
        key = SHORT_NAMES.get(name.strip(), name.strip())
        if not sep or key not in _RANGES:
            raise ConfigError("believe", item, f"KEY=VALUE with KEY among {', '.join(SHORT_NAMES)}, "
                                               f"{', '.join(_RANGES)}, and VALUE a number or a factor such as 1.15x")
        value = value.strip()
        try:
            table[key] = float(value)
        except ValueError:
            table[key] = value
    return table


class _Device(Protocol):
    """What a variant needs of a :class:`~haptics.device.config.DeviceConfig` (which imports this module)."""

    estimators: EstimatorParams
    beliefs: ModelBeliefs

    def estimator_setup(self, beliefs: ModelBeliefs | None = None) -> EstimatorSetup: ...


@dataclass(frozen=True)
class EstimatorVariant:
    """One estimator as an experiment runs it.

    Attributes
    ----------
    label : str
        Its name in the results.
    name : str
        A registered estimator.
    params : object, optional
        Its parameter dataclass; ``None``: the configuration's for it.
    model : mapping of str to number or str, optional
        The beliefs it changes from the configuration's (:meth:`ModelBeliefs.replaced`: values
        or ``"1.15x"`` factors of the plant's, by key); stored as ``(key, Belief)`` pairs.
    """

    label: str
    name: str
    params: Any = None
    model: Any = ()

    def __post_init__(self) -> None:
        if not isinstance(self.label, str) or not self.label:
            raise ConfigError("label", self.label, "a non-empty string")
        given = dict(self.model) if self.model else {}
        object.__setattr__(self, "model", tuple(sorted(_beliefs(given).items())))

    def parameters(self, config: _Device) -> Any:
        """The parameters it runs with on ``config``."""
        return config.estimators.of(self.name) if self.params is None else self.params

    def beliefs(self, config: _Device) -> ModelBeliefs:
        """What it believes on ``config``: the configuration's beliefs with its own in their place."""
        return config.beliefs.replaced(dict(self.model))

    def build(self, config: _Device) -> Estimator:
        """The estimator, on ``config``'s tick and encoder, with its parameters and beliefs."""
        return make_estimator(self.name, config.estimator_setup(self.beliefs(config)), self.parameters(config))

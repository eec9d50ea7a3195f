"""The device's whole configuration, and its TOML form.

A TOML file has one table per section below. A section left out keeps the base device's (the
defaults, or for ``haptics run`` the scene's own device); a section given must hold every key of
its dataclass, and no other (so a typo cannot pass silently). ``haptics config`` prints the
defaults as a complete file to start from. The ``[hand]`` section is optional: the default
device has no hand on the handle (a bench test); the scenes of ``haptics run`` bring their own.

The estimators' parameters are tables ``[estimators.NAME]``, NAME a registered estimator that
takes parameters (:func:`~estimation.registry.parameterised_names`), its keys the fields of that
estimator's parameter dataclass. Unlike a device section, such a table gives only the keys it
changes; the others keep the base's. A device section describes one physical device, whose every
number must be the user's own; an estimator table tunes a filter whose defaults are chosen, and
one changes one knob of it. An unknown estimator or key is refused all the same, and every value
is checked by its dataclass and by building the estimator on the configured device (a cut-off
below the Nyquist frequency, a window of at least one tick), the error naming
``estimators.NAME.KEY``. Every estimator made from a configuration is made by
:meth:`DeviceConfig.make_estimator`, with these parameters.

Two tables under ``[estimators]`` are not estimators' (:mod:`haptics.device.beliefs`):
``[estimators.model]``, the motor model the estimators believe (R, L, K, the inertia, each a value
or a factor of the plant's such as ``"1.15x"``; the keys it leaves out keep the base's), and
``[estimators.variants.LABEL]``, the labelled estimators the velocity experiment runs: the key
``estimator`` (a registered name), the keys of its parameters it changes, and a ``model`` table of
the beliefs it changes.

A file may start from a preset (:mod:`haptics.device.presets`): a top-level ``preset = "NAME"``
lays the preset's sections over the base first, then the file's own sections over them.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import sys
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from estimation import Estimator, EstimatorSetup, checks, make_estimator
from estimation.errors import ConfigError
from estimation.registry import EstimatorParams, estimator_names, parameterised_names
from haptics.device.beliefs import EstimatorVariant, ModelBeliefs
from haptics.device.driver import DriverParams
from haptics.device.hand import HandParams
from haptics.device.mechanism import MechanismParams
from haptics.device.motor import DCMotorParams
from haptics.device.sensors import AnalogSensorParams, EncoderParams

__all__ = ["AUTO_STEP", "ESTIMATORS", "MAX_TICK_S", "MIN_TICK_S", "MODEL", "PRESET", "VARIANTS", "DeviceConfig",
           "Integrator", "SimulationParams", "believing", "config_from_dict", "device_from_properties", "dump_config",
           "estimators_from_properties", "flat_config", "from_preset", "load_config", "tick_of_rate"]


#: Fewest physics steps per tick.
MIN_SUBSTEPS = 10
#: Most physics steps per tick, an explicit step's or the auto step's.
MAX_SUBSTEPS = 1000
#: Shortest tick, s (100 kHz).
MIN_TICK_S = 1e-5
#: Longest tick, s (1 Hz).
MAX_TICK_S = 1.0


def tick_of_rate(key: str, rate_Hz: object) -> float:
    """The tick of a loop rate given as ``key`` (``1 / rate_Hz``, s).

    Raises
    ------
    ConfigError
        (key ``key``) unless the tick is from :data:`MIN_TICK_S` to :data:`MAX_TICK_S`.
    """
    tick = 1.0 / checks.positive(key, rate_Hz)
    if not MIN_TICK_S <= tick <= MAX_TICK_S:  # the tick compared, as SimulationParams compares it
        raise ConfigError(key, rate_Hz, f"a rate from {1 / MAX_TICK_S:g} to {1 / MIN_TICK_S:g} Hz (a tick the "
                                        "simulation takes)")
    return tick


#: The word of :attr:`SimulationParams.physics_step_s` that derives the step from the motor.
AUTO_STEP = "auto"


class Integrator(enum.StrEnum):
    """MuJoCo integrators the simulated plant may use (:attr:`SimulationParams.integrator`); each
    member is MuJoCo's own word for it, the word a TOML file gives."""

    IMPLICITFAST = "implicitfast"
    RK4 = "RK4"


@dataclass(frozen=True, kw_only=True)
class SimulationParams:
    """Timing of the simulated plant.

    Attributes
    ----------
    tick_s : float
        Control tick, s (1e-3 s for 1 kHz; 1e-5 to 1).
    physics_step_s : float or "auto"
        MuJoCo step, s. ``"auto"`` (the default) derives it from the motor
        (:func:`haptics.device.timing.substeps`): the largest whole fraction of the tick no longer
        than half the electrical time constant L/R and a hundredth of the mechanical one R J/K^2,
        never more than tick_s / 10 and never less than tick_s / 1000 (with a warning, for a motor
        that would need more). A number (> 0) must divide the tick a whole number of times, at
        least 10; a step coarser than the motor's bound is allowed, with a warning
        naming the ratio (:func:`haptics.device.timing.step_warning`).
    integrator : Integrator
        MuJoCo's integrator: ``"implicitfast"`` (the default: stable with any damping, first
        order: a torque held over a tick moves the handle ``1 + 1 / substeps`` times the exact
        distance) or ``"RK4"`` (fourth order for the mechanics: the exact zero-order-hold response
        to 1e-8 with no inductance, for comparisons with sampled-data theory, at a higher cost;
        with inductance its current is first order); the word is accepted and stored as the
        member.
    """

    tick_s: float = 1e-3
    physics_step_s: float | str = AUTO_STEP
    integrator: Integrator = Integrator.IMPLICITFAST

    def __post_init__(self) -> None:
        checks.positive("tick_s", self.tick_s)
        if self.tick_s < MIN_TICK_S:
            raise ConfigError("tick_s", self.tick_s, f"at least {MIN_TICK_S:g} s (a rate of at most "
                                                     f"{1 / MIN_TICK_S:g} Hz: a tick's work takes tens of "
                                                     "microseconds)")
        if self.tick_s > MAX_TICK_S:
            raise ConfigError("tick_s", self.tick_s, f"at most {MAX_TICK_S:g} s (a rate of at least "
                                                     f"{1 / MAX_TICK_S:g} Hz: a haptic loop's)")
        if isinstance(self.physics_step_s, str):
            if self.physics_step_s != AUTO_STEP:
                raise ConfigError("physics_step_s", self.physics_step_s, f'a step in s, or "{AUTO_STEP}"')
        else:
            checks.positive("physics_step_s", self.physics_step_s)
            ratio = self.tick_s / self.physics_step_s
            if abs(ratio - round(ratio)) > 1e-9 * ratio:
                raise ConfigError("physics_step_s", self.physics_step_s,
                                  f"a step that divides tick_s = {self.tick_s} s a whole number of times")
            if round(ratio) < MIN_SUBSTEPS:
                raise ConfigError("physics_step_s", self.physics_step_s,
                                  f"at most tick_s / {MIN_SUBSTEPS} = {self.tick_s / MIN_SUBSTEPS} s")
            if round(ratio) > MAX_SUBSTEPS:
                raise ConfigError("physics_step_s", self.physics_step_s,
                                  f"at least tick_s / {MAX_SUBSTEPS} = {self.tick_s / MAX_SUBSTEPS:g} s "
                                  f"({round(ratio)} physics steps a tick would run the simulation thousands "
                                  "of times slower than the auto step)")
        if self.integrator not in tuple(Integrator):
            raise ConfigError("integrator", self.integrator, f"one of {', '.join(Integrator)}")
        object.__setattr__(self, "integrator", Integrator(self.integrator))


@dataclass(frozen=True, kw_only=True)
class DeviceConfig:
    """Everything the simulated device is built from (one joint's worth; every joint alike), and
    the estimators that run on it: their parameters (``estimators``), the motor model they believe
    (``beliefs``, default the plant's own) and the labelled variants an experiment runs
    (``variants``, default none: the experiment's own)."""

    motor: DCMotorParams = field(default_factory=DCMotorParams)
    driver: DriverParams = field(default_factory=DriverParams)
    encoder: EncoderParams = field(default_factory=EncoderParams)
    current_sensor: AnalogSensorParams = field(default_factory=AnalogSensorParams)
    voltage_sensor: AnalogSensorParams = field(default_factory=AnalogSensorParams.voltage_divider)
    mechanism: MechanismParams = field(default_factory=MechanismParams)
    hand: HandParams | None = None
    simulation: SimulationParams = field(default_factory=SimulationParams)
    estimators: EstimatorParams = field(default_factory=EstimatorParams)
    beliefs: ModelBeliefs = field(default_factory=ModelBeliefs)
    variants: tuple[EstimatorVariant, ...] = ()

    def make_estimator(self, name: str, setup: EstimatorSetup | None = None) -> Estimator:
        """The estimator registered as ``name``, with this configuration's parameters for it.

        Parameters
        ----------
        name : str
            A registered estimator name.
        setup : EstimatorSetup, optional
            What it believes of the device; default :meth:`estimator_setup`, the configured
            beliefs (pass that once computed to build many).

        Raises
        ------
        ConfigError
            If ``name`` is not registered, or its parameters do not suit the set-up.
        """
        return make_estimator(name, self.estimator_setup() if setup is None else setup, self.estimators.of(name))

    def estimator_setup(self, beliefs: ModelBeliefs | None = None) -> EstimatorSetup:
        """What the estimators believe: the plant's set-up (:meth:`plant_setup`) with ``beliefs``
        (default :attr:`beliefs`) in place of its motor constants."""
        return (self.beliefs if beliefs is None else beliefs).apply(self.plant_setup())

    def plant_setup(self) -> EstimatorSetup:
        """An estimator set-up that believes this device's true motor model and inertia (rotor,
        handle and hand, reflected to the motor shaft through the ratio squared)."""
        mech = self.mechanism
        outside = mech.handle_inertia_kgm2 + (self.hand.inertia_kgm2 if self.hand else 0.0)
        return EstimatorSetup(
            dt_s=self.simulation.tick_s,
            counts_per_rev=self.encoder.counts_per_rev,
            resistance_ohm=self.motor.resistance_ohm,
            inductance_H=self.motor.inductance_H,
            torque_constant_NmA=self.motor.torque_constant_NmA,
            inertia_kgm2=self.motor.rotor_inertia_kgm2 + outside / mech.transmission_ratio**2,
        )


_SECTION_TYPES: dict[str, type] = {
    "motor": DCMotorParams,
    "driver": DriverParams,
    "encoder": EncoderParams,
    "current_sensor": AnalogSensorParams,
    "voltage_sensor": AnalogSensorParams,
    "mechanism": MechanismParams,
    "hand": HandParams,
    "simulation": SimulationParams,
}


def _section(name: str, cls: type, table: object) -> Any:
    if not isinstance(table, dict):
        raise ConfigError(name, table, "a table of keys")
    names = [f.name for f in fields(cls)]
    for key in table:
        if key not in names:
            raise ConfigError(f"{name}.{key}", table[key], f"no such key; [{name}] takes {', '.join(names)}")
    for key in names:
        if key not in table:
            raise ConfigError(f"{name}.{key}", None, "a value: every key of a section given must be set")
    try:
        return cls(**table)
    except ConfigError as error:
        raise error.with_prefix(name) from None


#: The section of the estimators' tables, ``[estimators.NAME]``.
ESTIMATORS = "estimators"
#: The estimators' believed motor model, ``[estimators.model]``.
MODEL = "model"
#: The labelled variants, ``[estimators.variants.LABEL]``.
VARIANTS = "variants"
#: The top-level key of the preset a file starts from.
PRESET = "preset"


def _estimator_keys(where: str, name: str, keys: dict[str, Any], base: EstimatorParams) -> Any:
    """The parameters of estimator ``name``, ``base``'s with ``keys`` replaced; errors name ``where.KEY``."""
    params = base.of(name)
    allowed = [f.name for f in fields(params)] if params is not None else []
    for key in keys:
        if key not in allowed:
            takes = f"[{where}] takes {', '.join(allowed)}" if allowed else f"{name} takes no parameters"
            raise ConfigError(f"{where}.{key}", keys[key], f"no such key; {takes}")
    if params is None:
        return None
    try:
        return dataclasses.replace(params, **keys)
    except ConfigError as error:
        raise error.with_prefix(where) from None


def _estimators(table: object, base: EstimatorParams) -> dict[str, Any]:
    """The parameters of each estimator ``[estimators.NAME]`` names, its keys left out from ``base``
    (the tables ``model`` and ``variants`` are not estimators')."""
    names = parameterised_names()
    if not isinstance(table, dict):
        raise ConfigError(ESTIMATORS, table, f"a table of estimator tables, [{ESTIMATORS}.NAME]")
    given = {}
    for name, keys in table.items():
        if name in (MODEL, VARIANTS):
            continue
        where = f"{ESTIMATORS}.{name}"
        if name not in names:
            why = "an estimator with parameters" if name == "encoder" else "a registered estimator"
            raise ConfigError(where, keys, f"{why}, {MODEL} or {VARIANTS}; [{ESTIMATORS}.NAME] takes NAME among "
                                           f"{', '.join(names)}")
        if not isinstance(keys, dict):
            raise ConfigError(where, keys, "a table of keys")
        given[name] = _estimator_keys(where, name, keys, base)
    return given


def _model(table: object, base: ModelBeliefs, where: str) -> ModelBeliefs:
    """``base`` with the beliefs ``table`` gives; errors name ``where.KEY``."""
    try:
        return base.replaced(table)  # type: ignore[arg-type]
    except ConfigError as error:
        raise (ConfigError(where, table, "a table of believed constants") if error.key == MODEL
               else error.with_prefix(where)) from None


def _variants(table: object, params: EstimatorParams) -> tuple[EstimatorVariant, ...]:
    """The variants ``[estimators.variants.LABEL]`` gives, their parameters from ``params``."""
    where = f"{ESTIMATORS}.{VARIANTS}"
    if not isinstance(table, dict):
        raise ConfigError(where, table, f"a table of variants, [{where}.LABEL]")
    variants = []
    for label, keys in table.items():
        at = f"{where}.{label}"
        if not isinstance(keys, dict):
            raise ConfigError(at, keys, "a table with the key estimator")
        keys = dict(keys)
        name = keys.pop("estimator", None)
        if name not in estimator_names():
            raise ConfigError(f"{at}.estimator", name, f"a registered estimator, one of {', '.join(estimator_names())}")
        model = keys.pop(MODEL, {})
        _model(model, ModelBeliefs(), f"{at}.{MODEL}")
        variants.append(EstimatorVariant(label, name, _estimator_keys(at, name, keys, params) if keys else None,
                                         model))
    return tuple(variants)


def from_preset(name: object, base: DeviceConfig | None = None) -> DeviceConfig:
    """``base`` (default: the defaults) with the sections of the preset ``name`` laid over it
    (:mod:`haptics.device.presets`).

    Raises
    ------
    ConfigError
        (key ``preset``) if there is no such preset.
    """
    from haptics.device.presets import preset_table

    return config_from_dict(preset_table(name), base)


def config_from_dict(data: dict[str, Any], base: DeviceConfig | None = None) -> DeviceConfig:
    """Build a :class:`DeviceConfig` from parsed TOML (see the module docstring); the sections
    and estimator keys left out come from ``base`` (default: the defaults), laid over the preset
    ``data`` names first, if it names one."""
    base = base or DeviceConfig()
    if PRESET in data:
        base = from_preset(data[PRESET], base)
    for name in data:
        if name not in _SECTION_TYPES and name not in (ESTIMATORS, PRESET):
            raise ConfigError(name, data[name],
                              f"no such section; sections are {', '.join(_SECTION_TYPES)}, {ESTIMATORS} "
                              f"(and the key {PRESET})")
    sections = {name: _section(name, _SECTION_TYPES[name], table) for name, table in data.items()
                if name in _SECTION_TYPES}
    tables = data.get(ESTIMATORS, {})
    given = _estimators(tables, base.estimators)
    estimators = base.estimators.replaced(given)
    changes: dict[str, Any] = {}
    if MODEL in tables:
        changes["beliefs"] = _model(tables[MODEL], base.beliefs, f"{ESTIMATORS}.{MODEL}")
    if VARIANTS in tables:
        changes["variants"] = _variants(tables[VARIANTS], estimators)
    config = dataclasses.replace(base, **sections, **changes, estimators=estimators)
    # what only the device decides (a cut-off below Nyquist, a window of a tick or more, a
    # believed model the estimators accept)
    for name in given:
        try:
            config.make_estimator(name)
        except ConfigError as error:
            raise error.with_prefix(f"{ESTIMATORS}.{name}") from None
    for variant in config.variants:
        try:
            variant.build(config)
        except ConfigError as error:
            raise error.with_prefix(f"{ESTIMATORS}.{VARIANTS}.{variant.label}") from None
    return config


def believing(config: DeviceConfig, table: dict[str, Any], where: str = "believe") -> DeviceConfig:
    """``config`` with the beliefs ``table`` gives (:meth:`ModelBeliefs.replaced`) in place of its
    own; errors name ``where.KEY``."""
    return dataclasses.replace(config, beliefs=_model(table, config.beliefs, where))


def load_config(path: str | Path, base: DeviceConfig | None = None) -> DeviceConfig:
    """Read a TOML file into a :class:`DeviceConfig`, its missing sections from ``base``.

    Raises
    ------
    ConfigError
        On an unreadable or malformed file, and on any bad section, key or value.
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_file():
            raise ConfigError("config", str(path), "a regular file (this is a directory, a device or a pipe)")
        with path.open("rb") as f:
            data = tomllib.load(f)
    except OSError as error:
        raise ConfigError("config", str(path), f"a readable TOML file ({error.strerror})") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError("config", str(path), f"valid TOML ({error})") from None
    except UnicodeDecodeError:
        raise ConfigError("config", str(path), "a TOML file, which is UTF-8 text (this one is not)") from None
    except ValueError:  # an integer of more digits than Python converts
        raise ConfigError("config", str(path), f"a TOML file whose integers have at most "
                                               f"{sys.get_int_max_str_digits()} digits") from None
    except RecursionError:
        raise ConfigError("config", str(path), "a TOML file nested less deeply") from None
    return config_from_dict(data, base)


def _toml_value(value: object) -> str:
    if isinstance(value, str):  # a StrEnum member too: its word
        return f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)


def _rows(header: str, values: Mapping[str, object]) -> list[str]:
    return [f"[{header}]", *(f"{k} = {_toml_value(v)}" for k, v in values.items()), ""]


def _table(header: str, params: object) -> list[str]:
    return _rows(header, dataclasses.asdict(params))


def dump_config(config: DeviceConfig, *, include_hand: bool = True) -> str:
    """``config`` as a complete TOML file, every estimator's table in full, the believed model and
    the variants; the hand's defaults are written if it has none."""
    lines: list[str] = []
    for name in _SECTION_TYPES:
        params = getattr(config, name)
        if params is None:
            if not include_hand:
                continue
            lines.append("# remove this section for a bench test with no hand on the handle")
            params = HandParams()
        lines.extend(_table(name, params))
    lines.append(f"# the estimators' parameters: an [{ESTIMATORS}.NAME] table may give only the keys it changes")
    for name in parameterised_names():
        lines.extend(_table(f"{ESTIMATORS}.{name}", config.estimators.of(name)))
    lines.append('# the motor model the estimators believe: a value, or a factor of the plant\'s ("1x": its own)')
    lines.extend(_rows(f"{ESTIMATORS}.{MODEL}", config.beliefs.table()))
    for v in config.variants:
        label = _toml_value(v.label)
        params = {} if v.params is None else dataclasses.asdict(v.params)
        lines.extend(_rows(f"{ESTIMATORS}.{VARIANTS}.{label}", {"estimator": v.name, **params}))
        if v.model:
            lines.extend(_rows(f"{ESTIMATORS}.{VARIANTS}.{label}.{MODEL}", {k: b.spelled() for k, b in v.model}))
    return "\n".join(lines)


def flat_config(config: DeviceConfig) -> dict[str, Any]:
    """Every value of ``config`` by its dotted TOML key: ``section.key`` (no ``hand.*`` for a
    device with no hand), then ``estimators.NAME.KEY`` for every estimator that takes parameters,
    then the believed model, ``estimators.model.KEY`` (a factor as its string, ``"1.15x"``): the
    recording's ``config`` property; :func:`device_from_properties` reads it back. The variants
    are not in it."""
    flat: dict[str, Any] = {}
    for name in _SECTION_TYPES:
        params = getattr(config, name)
        if params is not None:
            flat.update({f"{name}.{k}": v for k, v in dataclasses.asdict(params).items()})
    for name in parameterised_names():
        flat.update({f"{ESTIMATORS}.{name}.{k}": v for k, v in dataclasses.asdict(config.estimators.of(name)).items()})
    flat.update({f"{ESTIMATORS}.{MODEL}.{k}": v for k, v in config.beliefs.table().items()})
    return flat


def _tables(properties: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted keys (``a.b.c``) as nested tables, an infinity's string (``"inf"``) as the number."""
    data: dict[str, Any] = {}
    for key, value in properties.items():
        *path, last = key.split(".")
        table = data
        for part in path:
            table = table.setdefault(part, {})
        table[last] = float(value) if value in ("inf", "-inf") else value
    return data


def device_from_properties(properties: Mapping[str, Any]) -> DeviceConfig:
    """The device a recording's ``config`` property (:func:`flat_config`) describes, checked as a
    TOML file is: a run recorded without a hand has none.

    Raises
    ------
    ConfigError
        On an unknown or missing key, or a bad value, named ``section.key``.
    """
    data = _tables(properties)
    return config_from_dict(data, DeviceConfig())


def estimators_from_properties(properties: Mapping[str, Any]) -> EstimatorParams:
    """The estimators' parameters among the keys of :func:`flat_config` in ``properties`` (a
    recording's ``config``; an infinity may be the string ``"inf"``), checked as a TOML file's are.

    The estimators and keys it does not name keep their defaults: a run recorded before the
    estimators' parameters were recorded ran them at their defaults.

    Raises
    ------
    ConfigError
        On an unknown estimator or key, or a bad value, named ``estimators.NAME.KEY``.
    """
    tables = _tables({k: v for k, v in properties.items() if k.startswith(f"{ESTIMATORS}.")}).get(ESTIMATORS, {})
    tables.pop(MODEL, None)
    defaults = EstimatorParams()
    return defaults.replaced(_estimators(tables, defaults))

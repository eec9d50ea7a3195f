"""The device's whole configuration, and its TOML form.

A TOML file has one table per section below. A section left out keeps the base device's (the
defaults, or for ``haptics run`` the scene's own device); a section given must hold every key of
its dataclass, and no other (so a typo cannot pass silently). ``haptics config`` prints the
defaults as a complete file to start from. The ``[hand]`` section is optional: the default
device has no hand on the handle (a bench test); the scenes of ``haptics run`` bring their own.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from estimation import EstimatorSetup, checks
from estimation.errors import ConfigError
from haptics.driver import DriverParams
from haptics.hand import HandParams
from haptics.mechanism import MechanismParams
from haptics.motor import DCMotorParams
from haptics.sensors import AnalogSensorParams, EncoderParams

__all__ = ["DeviceConfig", "SimulationParams", "config_from_dict", "dump_config", "load_config"]


#: Fewest physics steps per tick.
MIN_SUBSTEPS = 10
#: MuJoCo integrators the simulated plant may use.
INTEGRATORS = ("implicitfast", "RK4")


@dataclass(frozen=True, kw_only=True)
class SimulationParams:
    """Timing of the simulated plant.

    Attributes
    ----------
    tick_s:
        Control tick (1e-3 s for 1 kHz, > 0).
    physics_step_s:
        MuJoCo step (> 0); the tick must be a whole multiple of it, at least 10 times it (the
        motor's electrical time constant, 0.1 ms, must be resolved).
    integrator:
        MuJoCo's integrator: ``"implicitfast"`` (the default: stable with any damping, first
        order: a torque held over a tick moves the handle ``1 + 1 / substeps`` times the exact
        distance) or ``"RK4"`` (fourth order: the exact zero-order-hold response to 1e-8, for
        comparisons with sampled-data theory, at about three times the cost).
    """

    tick_s: float = 1e-3
    physics_step_s: float = 1e-4
    integrator: str = "implicitfast"

    def __post_init__(self) -> None:
        checks.positive("tick_s", self.tick_s)
        checks.positive("physics_step_s", self.physics_step_s)
        ratio = self.tick_s / self.physics_step_s
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError("physics_step_s", self.physics_step_s,
                              f"a step that divides tick_s = {self.tick_s} s a whole number of times")
        if round(ratio) < MIN_SUBSTEPS:
            raise ConfigError("physics_step_s", self.physics_step_s,
                              f"at most tick_s / {MIN_SUBSTEPS} = {self.tick_s / MIN_SUBSTEPS} s")
        if self.integrator not in INTEGRATORS:
            raise ConfigError("integrator", self.integrator, f"one of {', '.join(INTEGRATORS)}")

    @property
    def substeps(self) -> int:
        """Physics steps per tick."""
        return round(self.tick_s / self.physics_step_s)


@dataclass(frozen=True, kw_only=True)
class DeviceConfig:
    """Everything the simulated device is built from (one joint's worth; every joint alike)."""

    motor: DCMotorParams = field(default_factory=DCMotorParams)
    driver: DriverParams = field(default_factory=DriverParams)
    encoder: EncoderParams = field(default_factory=EncoderParams)
    current_sensor: AnalogSensorParams = field(default_factory=AnalogSensorParams)
    voltage_sensor: AnalogSensorParams = field(default_factory=AnalogSensorParams.voltage_divider)
    mechanism: MechanismParams = field(default_factory=MechanismParams)
    hand: HandParams | None = None
    simulation: SimulationParams = field(default_factory=SimulationParams)

    def estimator_setup(self) -> EstimatorSetup:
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


def config_from_dict(data: dict[str, Any], base: DeviceConfig | None = None) -> DeviceConfig:
    """Build a :class:`DeviceConfig` from parsed TOML (see the module docstring); the sections
    left out come from ``base`` (default: the defaults)."""
    for name in data:
        if name not in _SECTION_TYPES:
            raise ConfigError(name, data[name], f"no such section; sections are {', '.join(_SECTION_TYPES)}")
    sections = {name: _section(name, _SECTION_TYPES[name], table) for name, table in data.items()}
    return dataclasses.replace(base or DeviceConfig(), **sections)


def load_config(path: str | Path, base: DeviceConfig | None = None) -> DeviceConfig:
    """Read a TOML file into a :class:`DeviceConfig`, its missing sections from ``base``.

    Raises
    ------
    ConfigError
        On an unreadable or malformed file, and on any bad section, key or value.
    """
    path = Path(path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except OSError as error:
        raise ConfigError("config", str(path), f"a readable TOML file ({error.strerror})") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError("config", str(path), f"valid TOML ({error})") from None
    return config_from_dict(data, base)


def _toml_value(value: object) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)


def dump_config(config: DeviceConfig, *, include_hand: bool = True) -> str:
    """``config`` as a complete TOML file; the hand's defaults are written if it has none."""
    lines: list[str] = []
    for name in _SECTION_TYPES:
        params = getattr(config, name)
        if params is None:
            if not include_hand:
                continue
            lines.append("# remove this section for a bench test with no hand on the handle")
            params = HandParams()
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in dataclasses.asdict(params).items())
        lines.append("")
    return "\n".join(lines)

"""Motor drivers: a PWM H-bridge in voltage mode and a current (torque) drive.

Voltage mode. The command is a terminal voltage. The bridge turns it into a duty cycle
``d = V / V_s`` clipped to [-1, 1] and quantised to ``2**duty_bits`` steps; the motor sees
the PWM-averaged voltage (the ripple at ``pwm_frequency_Hz`` is far above the electrical
corner and is not resolved) less the dead-time error of a full bridge,
``2 t_dead f_pwm V_s sgn(i)``, which always opposes the current. The result is clipped to
the supply.

Current mode. The command is an armature current, clipped to ``current_limit_A``. The
drive applies ``V = R i_cmd + K w`` (back-EMF compensated, as MuJoCo's ``dcmotor``
controller does) clipped to the supply, so the current follows the command with the
electrical time constant L/R: the current loop's bandwidth is ``R / (2 pi L)``, 1.55 kHz for
the default motor, and it falls as soon as the voltage saturates.

A non-finite command is applied as zero: hardware cannot apply NaN.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from estimation import checks
from estimation.errors import ConfigError

__all__ = ["DriveMode", "DriverParams", "PwmBridge", "clip"]


def clip(x: float, limit: float) -> float:
    """``x`` clipped to ``[-limit, limit]`` (a conditional: cheaper than min/max)."""
    return limit if x > limit else (-limit if x < -limit else x)


class DriveMode(enum.StrEnum):
    """How the device's command is applied to the motor (:attr:`DriverParams.mode`); each member is
    the word a TOML file or the command line gives."""

    VOLTAGE = "voltage"
    CURRENT = "current"


@dataclass(frozen=True, kw_only=True)
class DriverParams:
    """Driver parameters, SI units.

    Attributes
    ----------
    mode : DriveMode
        ``"current"`` (command in A, the default: haptic devices render torque) or ``"voltage"``
        (PWM H-bridge, command in V); the word is accepted and stored as the member.
    supply_V : float
        Bridge supply voltage, V, also the voltage limit (1e-3 to 1e4).
    pwm_frequency_Hz : float
        PWM carrier frequency, Hz (1 to 1e8), sets the dead-time error.
    duty_bits : int
        Duty-cycle resolution in bits (1 to 32): ``2**duty_bits`` steps over [-1, 1].
    dead_time_s : float
        Dead time per switching edge, s (>= 0, at most half a PWM period: ``2 t_dead f_pwm <= 1``).
    current_limit_A : float
        Largest current command, A (1e-6 to 1e4), current mode.
    """

    mode: DriveMode = DriveMode.CURRENT
    supply_V: float = 24.0
    pwm_frequency_Hz: float = 20e3
    duty_bits: int = 12
    dead_time_s: float = 0.1e-6
    current_limit_A: float = 3.0

    def __post_init__(self) -> None:
        if self.mode not in tuple(DriveMode):
            raise ConfigError("mode", self.mode, f"one of {', '.join(DriveMode)}")
        object.__setattr__(self, "mode", DriveMode(self.mode))
        # wide enough for any motor driver, narrow enough that the duty, the dead-time error and
        # the torque (K times the current) stay finite numbers
        checks.between("supply_V", self.supply_V, 1e-3, 1e4, "a motor driver's supply, V")
        checks.between("pwm_frequency_Hz", self.pwm_frequency_Hz, 1.0, 1e8, "a PWM carrier, Hz")
        checks.integer_between("duty_bits", self.duty_bits, 1, 32, "bits of a duty cycle")
        checks.non_negative("dead_time_s", self.dead_time_s)
        if 2.0 * self.dead_time_s * self.pwm_frequency_Hz > 1.0:
            half = 0.5 / self.pwm_frequency_Hz
            raise ConfigError("dead_time_s", self.dead_time_s,
                              f"at most half a PWM period, {half:g} s at {self.pwm_frequency_Hz:g} Hz")
        checks.between("current_limit_A", self.current_limit_A, 1e-6, 1e4, "a drive's current, A")

    @property
    def dead_time_error_V(self) -> float:
        """Magnitude of the averaged dead-time voltage error, ``2 t_dead f_pwm V_s``."""
        return 2.0 * self.dead_time_s * self.pwm_frequency_Hz * self.supply_V


class PwmBridge:
    """The voltage-mode H-bridge of :class:`DriverParams` (see the module docstring)."""

    def __init__(self, params: DriverParams) -> None:
        self._vs = params.supply_V
        self._steps = float(2 ** (params.duty_bits - 1))
        self._dead = params.dead_time_error_V

    def applied_voltage(self, command_V: float, current_A: float) -> float:
        """The averaged terminal voltage the motor sees for ``command_V`` at ``current_A``."""
        if not math.isfinite(command_V):
            command_V = 0.0
        # d = clip(V / V_s, -1, 1), quantised to 2**bits steps over [-1, 1]
        duty = clip(command_V / self._vs, 1.0)
        duty = round(duty * self._steps) / self._steps
        # V = d V_s - 2 t_dead f_pwm V_s sgn(i)
        sign = (current_A > 0.0) - (current_A < 0.0)
        v = duty * self._vs - self._dead * sign
        return clip(v, self._vs)

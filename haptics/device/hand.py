"""The operator's hand: an impedance on the handle, driven by a scripted intent.

The hand grips the handle rigidly (its inertia adds to the handle's) and pulls it through a
spring and damper towards where the operator means it to be, plus any push torque:

    tau_hand = k (theta_i - theta) + b (w_i - w) + tau_i

``(theta_i, w_i, tau_i)`` is the intent at time t. Intents are small frozen objects; add
them (``SpeedHold(2.0) + Push(...)``) to combine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from estimation import checks

__all__ = ["HandParams", "Intent", "Push", "Sinusoid", "SpeedHold", "SpeedRamp", "Still"]


@dataclass(frozen=True, kw_only=True)
class HandParams:
    """Impedance of the hand at the handle's axis, SI units.

    Attributes
    ----------
    inertia_kgm2 : float
        Inertia the gripping hand adds to the handle, kg m^2 (0 to 10).
    stiffness_Nm_rad : float
        Grip stiffness k, N m/rad (0 to 1e18).
    damping_Nms_rad : float
        Grip damping b, N m s/rad (0 to 1e18).
    """

    inertia_kgm2: float = 2.0e-5
    stiffness_Nm_rad: float = 0.5
    damping_Nms_rad: float = 2.0e-3

    def __post_init__(self) -> None:
        # an inertia reflected to the motor that stays finite, and an impedance whose torques do at
        # any angle and speed, with room for the velocity experiment's dynamometer (a damping of
        # 100 K^2/R times the ratio squared: up to 1e16 N m s/rad within the motor's and ratio's ranges)
        checks.between("inertia_kgm2", self.inertia_kgm2, 0.0, 10.0, "a hand's, kg m^2")
        checks.between("stiffness_Nm_rad", self.stiffness_Nm_rad, 0.0, 1e18, "a grip's, N m/rad")
        checks.between("damping_Nms_rad", self.damping_Nms_rad, 0.0, 1e18, "a grip's or a dynamometer's, N m s/rad")


class Intent:
    """What the operator means to do: ``intent(t) -> (angle_rad, speed_rad_s, torque_Nm)``."""

    def __call__(self, t: float) -> tuple[float, float, float]:
        raise NotImplementedError

    def __add__(self, other: Intent) -> Intent:
        return _Sum(self, other)


@dataclass(frozen=True)
class _Sum(Intent):
    first: Intent
    second: Intent

    def __call__(self, t: float) -> tuple[float, float, float]:
        a1, w1, f1 = self.first(t)
        a2, w2, f2 = self.second(t)
        return a1 + a2, w1 + w2, f1 + f2


@dataclass(frozen=True)
class Still(Intent):
    """Hold the handle at ``angle_rad``."""

    angle_rad: float = 0.0

    def __call__(self, t: float) -> tuple[float, float, float]:
        return self.angle_rad, 0.0, 0.0


@dataclass(frozen=True)
class SpeedHold(Intent):
    """Turn at a constant ``speed_rad_s`` from angle 0 at t = 0."""

    speed_rad_s: float

    def __call__(self, t: float) -> tuple[float, float, float]:
        return self.speed_rad_s * t, self.speed_rad_s, 0.0


@dataclass(frozen=True)
class SpeedRamp(Intent):
    """Speed going linearly from ``start_rad_s`` to ``end_rad_s`` over ``duration_s``, then held."""

    start_rad_s: float
    end_rad_s: float
    duration_s: float

    def __post_init__(self) -> None:
        checks.positive("duration_s", self.duration_s)

    def __call__(self, t: float) -> tuple[float, float, float]:
        slope = (self.end_rad_s - self.start_rad_s) / self.duration_s
        if t <= self.duration_s:
            return self.start_rad_s * t + 0.5 * slope * t * t, self.start_rad_s + slope * t, 0.0
        ramp_angle = 0.5 * (self.start_rad_s + self.end_rad_s) * self.duration_s
        return ramp_angle + self.end_rad_s * (t - self.duration_s), self.end_rad_s, 0.0


@dataclass(frozen=True)
class Sinusoid(Intent):
    """``angle = offset + amplitude sin(2 pi f t + phase)``."""

    amplitude_rad: float
    frequency_Hz: float
    phase_rad: float = 0.0
    offset_rad: float = 0.0

    def __post_init__(self) -> None:
        checks.positive("frequency_Hz", self.frequency_Hz)

    def __call__(self, t: float) -> tuple[float, float, float]:
        w = 2.0 * math.pi * self.frequency_Hz
        x = w * t + self.phase_rad
        return self.offset_rad + self.amplitude_rad * math.sin(x), self.amplitude_rad * w * math.cos(x), 0.0


@dataclass(frozen=True)
class AngleStep(Intent):
    """A step of the angle to ``angle_rad`` at ``start_s``, taken at constant speed over ``rise_s``."""

    angle_rad: float
    start_s: float
    rise_s: float

    def __post_init__(self) -> None:
        checks.positive("rise_s", self.rise_s)

    def __call__(self, t: float) -> tuple[float, float, float]:
        if t <= self.start_s:
            return 0.0, 0.0, 0.0
        if t >= self.start_s + self.rise_s:
            return self.angle_rad, 0.0, 0.0
        speed = self.angle_rad / self.rise_s
        return speed * (t - self.start_s), speed, 0.0


@dataclass(frozen=True)
class Push(Intent):
    """A torque ``torque_Nm`` pressed from ``start_s`` for ``duration_s``."""

    torque_Nm: float
    start_s: float
    duration_s: float

    def __post_init__(self) -> None:
        checks.positive("duration_s", self.duration_s)

    def __call__(self, t: float) -> tuple[float, float, float]:
        on = self.start_s <= t < self.start_s + self.duration_s
        return 0.0, 0.0, self.torque_Nm if on else 0.0

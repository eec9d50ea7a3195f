"""Brushed DC motor parameters.

The armature obeys ``L di/dt + R i = V - K w`` and the rotor ``J w' = K i - b w - tau_c sgn w
- tau_load``; K is both the torque constant (N m/A) and the back-EMF constant (V s/rad).

Default: maxon RE 25, 25 mm, graphite brushes, 10 W, order number 118752 (24 V winding),
with the values the maxon catalogue lists for that order number: terminal resistance
2.32 ohm, terminal inductance 0.24 mH, torque constant 23.4 mN m/A, rotor inertia
10.3 g cm^2. They are consistent with each other: the speed constant of that winding,
408 rpm/V, is the same K (60 / (2 pi 408) = 23.4 mN m/A), and the mechanical time constant
R J / K^2 = 4.4 ms. Check them against the data sheet of your own motor. The catalogue gives
no friction split: the defaults put 0.5 mN m of brush (Coulomb) friction and 2e-7 N m s/rad
of viscous friction at the shaft, a no-load torque of about 0.7 mN m at 1000 rad/s, that is a
no-load current of about 30 mA, the order of small graphite-brushed motors.
"""

from __future__ import annotations

from dataclasses import dataclass

from estimation import checks

__all__ = ["RANGES", "DCMotorParams"]


#: The range of each motor constant (inductance: 0 too, for no electrical dynamics).
RANGES = {"resistance_ohm": (1e-4, 1e4), "inductance_H": (1e-9, 1.0), "torque_constant_NmA": (1e-5, 10.0),
          "rotor_inertia_kgm2": (1e-12, 10.0), "viscous_friction_Nms": (0.0, 1e3), "coulomb_friction_Nm": (0.0, 1e3)}


@dataclass(frozen=True, kw_only=True)
class DCMotorParams:
    """A brushed DC motor, SI units.

    Attributes
    ----------
    resistance_ohm : float
        Terminal resistance R, ohm (1e-4 to 1e4).
    inductance_H : float
        Terminal inductance L, H (1e-9 to 1, or 0, which removes the electrical dynamics).
    torque_constant_NmA : float
        Torque constant K, N m/A, equal to the back-EMF constant in V s/rad (1e-5 to 10; wire a
        reversed motor the other way round).
    rotor_inertia_kgm2 : float
        Rotor inertia J, kg m^2 (1e-12 to 10).
    viscous_friction_Nms : float
        Viscous friction b at the motor shaft, N m s/rad (0 to 1e3).
    coulomb_friction_Nm : float
        Coulomb (brush and bearing) friction at the motor shaft, N m (0 to 1e3).
    """

    resistance_ohm: float = 2.32
    inductance_H: float = 0.24e-3
    torque_constant_NmA: float = 23.4e-3
    rotor_inertia_kgm2: float = 10.3e-7
    viscous_friction_Nms: float = 2.0e-7
    coulomb_friction_Nm: float = 0.5e-3

    def __post_init__(self) -> None:
        # the ranges of brushed DC motors, from micromotors to kilowatt machines, wide enough for any
        # device and narrow enough that every derived quantity (time constants, K^2/R, the physics
        # step, the friction torques) stays a finite number
        for key, (low, high) in RANGES.items():
            if not (key == "inductance_H" and self.inductance_H == 0.0):  # 0: no electrical dynamics
                checks.between(key, getattr(self, key), low, high, "a brushed DC motor's")

    @property
    def electrical_time_constant_s(self) -> float:
        """L / R, 0.103 ms for the default."""
        return self.inductance_H / self.resistance_ohm

    def mechanical_time_constant_s(self, inertia_kgm2: float) -> float:
        """``R J / K^2`` for an inertia ``J`` at the motor shaft (the rotor's and what it drives,
        reflected), s: how fast the back-EMF brakes the rotor; 4.4 ms for the default rotor alone."""
        return self.resistance_ohm * inertia_kgm2 / self.torque_constant_NmA**2

    def steady_voltage(self, speed_rad_s: float) -> float:
        """Terminal voltage that holds ``speed_rad_s`` against the motor's own friction.

        ``V = K w + R (b w + tau_c sgn w) / K``.
        """
        k = self.torque_constant_NmA
        sign = (speed_rad_s > 0) - (speed_rad_s < 0)
        friction = self.viscous_friction_Nms * speed_rad_s + self.coulomb_friction_Nm * sign
        return k * speed_rad_s + self.resistance_ohm * friction / k

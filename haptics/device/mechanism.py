"""The handle and its transmission to the motor."""

from __future__ import annotations

from dataclasses import dataclass

from estimation import checks

__all__ = ["MAX_HANDLE_FRICTION", "MechanismParams"]

#: The largest friction at the handle: viscous, N m s/rad, and Coulomb, N m.
MAX_HANDLE_FRICTION = 1e3


@dataclass(frozen=True, kw_only=True)
class MechanismParams:
    """A handle driven by the motor through a capstan (or any fixed ratio).

    The motor turns ``transmission_ratio`` times per handle turn; the encoder is on the motor
    shaft. The rotor's inertia, viscous and Coulomb friction are reflected to the handle by
    the square of the ratio (inertia, viscous) and by the ratio (Coulomb).

    Attributes
    ----------
    transmission_ratio : float
        Motor turns per handle turn (1e-3 to 1e4); 1 for a direct-drive knob.
    handle_inertia_kgm2 : float
        Handle (and capstan drum) inertia about its axis, kg m^2 (1e-12 to 10).
    handle_viscous_friction_Nms : float
        Viscous friction at the handle, N m s/rad (0 to 1e3).
    handle_coulomb_friction_Nm : float
        Coulomb friction at the handle, N m (0 to 1e3).
    """

    transmission_ratio: float = 1.0
    handle_inertia_kgm2: float = 2.0e-7
    handle_viscous_friction_Nms: float = 0.0
    handle_coulomb_friction_Nm: float = 0.0

    def __post_init__(self) -> None:
        # wide enough for any handle, narrow enough that what is reflected to the motor (through the
        # ratio, or its square) stays a finite number
        checks.between("transmission_ratio", self.transmission_ratio, 1e-3, 1e4, "motor turns per handle turn")
        checks.between("handle_inertia_kgm2", self.handle_inertia_kgm2, 1e-12, 10.0, "a handle's, kg m^2")
        checks.between("handle_viscous_friction_Nms", self.handle_viscous_friction_Nms, 0.0, MAX_HANDLE_FRICTION,
                       "a handle's, N m s/rad")
        checks.between("handle_coulomb_friction_Nm", self.handle_coulomb_friction_Nm, 0.0, MAX_HANDLE_FRICTION,
                       "a handle's, N m")

"""The physics step from the motor's own time constants.

How the plant is integrated (:mod:`haptics.device.simulated`): over each physics step of length
``h``, MuJoCo's ``dcmotor`` integrates the armature current exactly for the speed at the start of
the step, and the rotor's speed is moved by the mean of the torques at the step's two ends (the
trapezoid rule: each motor is two half actuators, one acting with the current at the step's end,
one with the current at its start). What is left is of first order in ``h``:

- the back-EMF the current sees is half a step late: while the rotor speeds up, the current runs
  above the exact one by about ``h / (2 tau_m)`` of itself, ``tau_m = R J / K^2`` the mechanical
  time constant (``J`` the inertia at the motor shaft: rotor, handle and hand reflected);
- the trapezoid misses the curvature of the current's rise, an error of the order of
  ``h^2 / (12 tau_e t)`` of the speed at time ``t``, ``tau_e = L / R`` the electrical time constant.

Both are within 0.5 % of the exact step response (speed and current 1 ms into a voltage step, or a
current command) when ``h <= tau_e / ELECTRICAL_STEPS`` and ``h <= tau_m / MECHANICAL_STEPS``.
With ``physics_step_s = "auto"`` the step is the largest whole fraction of the tick within both
bounds, and never more than ``tick_s / MIN_SUBSTEPS`` nor less than ``tick_s / MAX_SUBSTEPS`` (a
motor whose time constants are shorter than that, L/R of picoseconds, would take billions of steps
a tick). A motor without inductance has no electrical state (its back-EMF acts as a damping that
the integrator treats implicitly) and no bound. A step coarser than the bound, explicit or the
auto step held at ``MAX_SUBSTEPS``, runs as given, and :func:`step_warning` says by how much.
"""

from __future__ import annotations

import math

from haptics.device.config import AUTO_STEP, MAX_SUBSTEPS, MIN_SUBSTEPS, DeviceConfig

__all__ = ["ELECTRICAL_STEPS", "MECHANICAL_STEPS", "largest_step_s", "physics_step_s", "step_warning", "substeps"]

#: Physics steps per electrical time constant L/R, at least.
ELECTRICAL_STEPS = 2.0

#: Physics steps per mechanical time constant R J / K^2, at least.
MECHANICAL_STEPS = 100.0


def _time_constants(config: DeviceConfig) -> tuple[float, float]:
    """The plant's L/R and R J/K^2 (its own inertia, whatever the estimators believe)."""
    motor = config.motor
    return motor.electrical_time_constant_s, motor.mechanical_time_constant_s(config.plant_setup().inertia_kgm2)


def largest_step_s(config: DeviceConfig) -> float:
    """The largest physics step that resolves the motor of ``config``:
    ``min(tau_e / ELECTRICAL_STEPS, tau_m / MECHANICAL_STEPS)``, s; infinite without inductance."""
    if config.motor.inductance_H == 0.0:
        return math.inf
    tau_e, tau_m = _time_constants(config)
    return min(tau_e / ELECTRICAL_STEPS, tau_m / MECHANICAL_STEPS)


def substeps(config: DeviceConfig) -> int:
    """Physics steps per tick: ``tick_s / physics_step_s`` for an explicit step; for ``"auto"``,
    the fewest (at least :data:`~haptics.device.config.MIN_SUBSTEPS`, at most
    :data:`~haptics.device.config.MAX_SUBSTEPS`) whose step is within :func:`largest_step_s`."""
    sim = config.simulation
    if sim.physics_step_s != AUTO_STEP:
        return round(sim.tick_s / sim.physics_step_s)
    return _auto_substeps(config)


def _auto_substeps(config: DeviceConfig) -> int:
    return min(MAX_SUBSTEPS, max(MIN_SUBSTEPS, _needed(config)))


def _needed(config: DeviceConfig) -> int:
    """The steps a tick the motor's bound asks for (:func:`largest_step_s`)."""
    # the ratio rounded first, so a tick that is a whole multiple of the bound gets that many steps
    return math.ceil(round(config.simulation.tick_s / largest_step_s(config), 9))


def physics_step_s(config: DeviceConfig) -> float:
    """The physics step the device runs at, s: ``tick_s / substeps(config)``."""
    return config.simulation.tick_s / substeps(config)


def step_warning(config: DeviceConfig) -> str | None:
    """One line naming by how much the physics step exceeds the motor's bound
    (:func:`largest_step_s`): an explicit ``physics_step_s``, or the auto step held at
    :data:`~haptics.device.config.MAX_SUBSTEPS`; ``None`` when it does not."""
    sim = config.simulation
    bound = largest_step_s(config)
    step = physics_step_s(config)
    ratio = step / bound
    if ratio <= 1.0 + 1e-9:
        return None
    tau_e, tau_m = _time_constants(config)
    constants = (f"{1e3 * bound:.3g} ms (L/R = {1e3 * tau_e:.3g} ms / {ELECTRICAL_STEPS:g}, R J/K^2 = "
                 f"{1e3 * tau_m:.3g} ms / {MECHANICAL_STEPS:g}): its current and speed may be off the exact motor's "
                 "by more than 0.5 %")
    if sim.physics_step_s == AUTO_STEP:
        return (f'simulation.physics_step_s = "{AUTO_STEP}" takes at most {MAX_SUBSTEPS} steps per tick, '
                f"{step:.3g} s, {ratio:.3g} times the largest step for this motor, {constants} (it asks for "
                f"{_needed(config):.3g} steps per tick)")
    return (f"simulation.physics_step_s = {sim.physics_step_s:g} s is {ratio:.3g} times the largest step for "
            f'this motor, {constants}; "{AUTO_STEP}" takes {_auto_substeps(config)} steps per tick')

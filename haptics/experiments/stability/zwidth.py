"""Z-width: which wall stiffness K and damping B a velocity source renders stably.

Every point ``(source, K, B)`` is a closed-loop wall simulation through the haptic loop on the
simulated device, with two standard probes (each ``ProbeParams.duration_s`` long, passivity
controller as asked, safety's start ramp off: each probe starts with the handle outside or on
the wall, where there is nothing to ramp):

* ``press``: the hand (the device's hand, or the default one) moves its intent at constant speed
  from the handle's rest angle into a wall ``gap_rad`` away, ``press_depth_rad`` past its surface,
  and holds it there: the hand presses into and holds at the wall;
* ``release``: the hand lets go of the handle on the wall surface, leaving a resting fingertip
  (``release_inertia_kgm2``, no stiffness, no damping) that pushes with a light constant torque
  ``push_Nm`` and holds it against the wall; the handle, its inertia and physical damping on the
  wall, settles onto the equilibrium ``push / K``: the closed loop that the sampled-data analysis
  (:mod:`haptics.experiments.stability.theory`) models.

Criterion (:func:`classify`), on the true handle angle: the probe's last three quarters are split
into an early window (second quarter) and a late window (last quarter); ``A`` is the rms of the
angle about its mean in a window, and ``sigma = ln(A_late / A_early) / dt`` the oscillation's
growth rate between the windows' centres. A probe is **unstable** if the handle leaves the wall
after its first contact (a bounce), a fault or torque saturation occurs, or the late oscillation
is above the level ``level_counts`` encoder counts rms (the quantisation level) and does not
decay faster than ``min_growth_per_s`` (default -0.5/s: not e-fold in 2 s): sustained energy
growth or a limit cycle above the quantisation level. Otherwise it is stable (quiet, or
decaying). Because the windows are fixed fractions of the run, the growth rate of a linear
oscillation does not depend on the run's length, nor does the verdict (a test checks it).

Noise-driven motion (:func:`run_point`). A stable wall whose damping acts on a noisy speed
estimate is pushed about by ``B`` times the noise, a random torque: its handle's rms grows as
``sqrt(B / K)`` and on soft, damped walls exceeds the level with no growth at all (``sigma``
of a stationary motion scatters about zero), which the criterion above cannot tell from a limit
cycle. So a probe found unstable by a growing or sustained oscillation is run again, with the
same seed, on the device with noiseless current and voltage sensors (:func:`noiseless`); if
that run is stable, the motion was the noise's forced response, not the loop's own, and the
probe's verdict is **noisy** (reason ``noise-driven``): the loop is stable, the wall buzzes.
A point is unstable if a probe is, else noisy if a probe is, else stable.

Seeds: each probe of each point draws its sensor noise from
``SeedSequence([seed, i_source, i_K, i_B, i_probe])``, so a serial run, a process pool or a
Dask cluster give identical results.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from estimation import checks
from estimation.errors import ConfigError
from haptics.device.config import DeviceConfig
from haptics.device.hand import AngleStep, HandParams, Intent, Push
from haptics.device.mechanism import MAX_HANDLE_FRICTION
from haptics.device.sensors import AnalogSensorParams, EncoderParams
from haptics.loop.params import LoopParams
from haptics.loop.passivity import PassivityParams
from haptics.loop.rotary import RunResult
from haptics.loop.safety import SafetyParams
from haptics.scenarios.catalog import Scenario
from scenes import Wall, WallParams

__all__ = ["PROBES", "MeasuredBound", "PointResult", "PointTask", "ProbeParams", "ProbeVerdict", "Verdict",
           "bisect_stiffness", "classify", "ideal_device", "idealise", "noiseless", "probe_seed", "run_point",
           "run_probe"]

#: The probes every point runs, in order.
PROBES = ("press", "release")

#: Reasons of an unstable probe that the sensors' noise alone can produce (a stationary motion above the level).
_NOISE_REASONS = ("growing", "sustained oscillation")


class Verdict(enum.Enum):
    """A probe's or a point's class."""

    STABLE = "stable"  # quiet or decaying
    NOISY = "noisy"  # stable loop, motion above the level driven by the sensors' noise
    UNSTABLE = "unstable"


@dataclass(frozen=True, kw_only=True)
class ProbeParams:
    """The standard probes and the stability criterion (module docstring).

    Attributes
    ----------
    duration_s : float
        Length of each probe, s (> 0); the first quarter settles, the second and last are scored.
    gap_rad : float
        press: distance from the handle's rest angle (0) to the wall, rad (>= 0).
    press_depth_rad : float
        press: how far past the wall surface the hand's intent goes, rad (> 0).
    press_rise_s : float
        press: time the intent takes to get there, at constant speed, s (> 0).
    push_Nm : float
        release: constant push holding the handle against the wall, N m (> 0).
    release_inertia_kgm2 : float
        release: inertia of the fingertip left on the handle, kg m^2 (>= 0; default the default
        hand's). The passivity controller's damping saturates at ``alpha_max`` = 0.05 N m s/rad,
        sized for a handle with a hand on it: on the bare 1.2e-6 kg m^2 knob a sampled damper that
        large is unstable by itself (above about ``2 m / T``).
    level_counts : float
        Oscillation level, in encoder counts rms, above which a non-decaying oscillation is
        unstable (> 0).
    min_growth_per_s : float
        An oscillation above the level decaying slower than this (1/s, negative) is sustained.
    """

    duration_s: float = 1.0
    gap_rad: float = 0.01
    press_depth_rad: float = 0.1
    press_rise_s: float = 0.05
    push_Nm: float = 0.02
    release_inertia_kgm2: float = 2.0e-5
    level_counts: float = 2.0
    min_growth_per_s: float = -0.5

    def __post_init__(self) -> None:
        checks.positive("duration_s", self.duration_s)
        checks.non_negative("gap_rad", self.gap_rad)
        checks.positive("press_depth_rad", self.press_depth_rad)
        checks.positive("press_rise_s", self.press_rise_s)
        checks.positive("push_Nm", self.push_Nm)
        checks.non_negative("release_inertia_kgm2", self.release_inertia_kgm2)
        checks.positive("level_counts", self.level_counts)
        checks.finite("min_growth_per_s", self.min_growth_per_s)


@dataclass(frozen=True)
class ProbeVerdict:
    """One probe's measurements and verdict.

    ``amplitude_late_noiseless_rad`` is the late rms of the same probe with noiseless sensors,
    where it was run (module docstring), else ``None``.
    """

    probe: str
    verdict: Verdict
    reason: str
    amplitude_early_rad: float
    amplitude_late_rad: float
    growth_per_s: float
    contacts: int
    fault_ticks: int
    saturated_ticks: int
    amplitude_late_noiseless_rad: float | None = None

    @property
    def stable(self) -> bool:
        """The loop is stable: the verdict is stable or noisy."""
        return self.verdict is not Verdict.UNSTABLE


@dataclass(frozen=True, kw_only=True)
class PointTask:
    """Everything one point needs (picklable, for a process pool or a Dask worker)."""

    source: str
    stiffness_Nm_rad: float
    damping_Nms_rad: float
    index: tuple[int, int, int]  # (i_source, i_K, i_B)
    seed: int
    config: DeviceConfig
    probe: ProbeParams
    passivity: bool
    observer_velocity: str | None = None


@dataclass(frozen=True)
class PointResult:
    """A point's verdict: unstable if a probe is, else noisy if a probe is, else stable."""

    source: str
    stiffness_Nm_rad: float
    damping_Nms_rad: float
    index: tuple[int, int, int]
    verdict: Verdict
    probes: tuple[ProbeVerdict, ...]

    @property
    def stable(self) -> bool:
        """The loop is stable: the verdict is stable or noisy."""
        return self.verdict is not Verdict.UNSTABLE

    @property
    def reason(self) -> str:
        """The first probe's reason (``probe: reason``) that sets the verdict, or ``stable``."""
        for v in self.probes:
            if v.verdict is self.verdict and v.verdict is not Verdict.STABLE:
                return f"{v.probe}: {v.reason}"
        return "stable"


def probe_seed(seed: int, index: tuple[int, int, int], probe_index: int) -> int:
    """The sensor-noise seed of one probe of one point: from ``SeedSequence([seed, *index, probe])``."""
    return int(np.random.SeedSequence([seed, *index, probe_index]).generate_state(1, np.uint64)[0])


def idealise(config: DeviceConfig) -> DeviceConfig:
    """``config`` with what the sampled-data theory's ZOH plant lacks removed.

    The motor's inductance (the torque follows the current command at once, a pure torque
    drive), Coulomb friction (motor and handle), sensor quantisation and noise (an encoder of
    2^40 counts/rev, ideal analog channels); the plant is integrated by RK4 (the default
    first-order integrator moves the handle ``1 + 1/substeps`` times too far under a held
    torque, which shifts the bound by 10 %). Inertia and viscous damping are kept.
    """
    return dataclasses.replace(
        config,
        motor=dataclasses.replace(config.motor, inductance_H=0.0, coulomb_friction_Nm=0.0),
        mechanism=dataclasses.replace(config.mechanism, handle_coulomb_friction_Nm=0.0),
        encoder=EncoderParams(counts_per_rev=2**40),
        current_sensor=AnalogSensorParams.ideal(),
        voltage_sensor=AnalogSensorParams.ideal(),
        simulation=dataclasses.replace(config.simulation, integrator="RK4"),
    )


def ideal_device(physical_damping_Nms_rad: float, tick_s: float = 1e-3,
                 base: DeviceConfig | None = None) -> DeviceConfig:
    """The device of the sampled-data theory: the handle alone, inertia and viscous damping ``b``.

    ``base`` (default: the default device) with its viscous damping all at the handle (``b``,
    N m s/rad), ten physics steps per tick of ``tick_s``, :func:`idealise`-d: its inertias and
    transmission are kept.
    """
    checks.between("physical_damping_Nms_rad", physical_damping_Nms_rad, 0.0, MAX_HANDLE_FRICTION,
                   "a handle's viscous damping, N m s/rad")
    checks.positive("tick_s", tick_s)
    base = base or DeviceConfig()
    return idealise(dataclasses.replace(
        base,
        motor=dataclasses.replace(base.motor, viscous_friction_Nms=0.0),
        mechanism=dataclasses.replace(base.mechanism, handle_viscous_friction_Nms=physical_damping_Nms_rad),
        simulation=dataclasses.replace(base.simulation, tick_s=tick_s, physics_step_s=tick_s / 10),
    ))


def noiseless(config: DeviceConfig) -> DeviceConfig:
    """``config`` with no noise on its current and voltage sensors (everything else kept: the
    ADCs, bandwidths and the encoder's quantisation)."""
    return dataclasses.replace(config, current_sensor=dataclasses.replace(config.current_sensor, noise_rms=0.0),
                               voltage_sensor=dataclasses.replace(config.voltage_sensor, noise_rms=0.0))


def _probe_setup(name: str, config: DeviceConfig, probe: ProbeParams) -> tuple[DeviceConfig, Intent, WallParams]:
    if name == "press":
        wall = probe.gap_rad
        intent: Intent = AngleStep(wall + probe.press_depth_rad, 0.0, probe.press_rise_s)
        return dataclasses.replace(config, hand=config.hand or HandParams()), intent, WallParams(angle_rad=wall)
    if name == "release":
        # the handle starts at rest on the surface (angle 0), pushed into the wall above it
        push = Push(probe.push_Nm, 0.0, 2.0 * probe.duration_s)
        fingertip = HandParams(inertia_kgm2=probe.release_inertia_kgm2, stiffness_Nm_rad=0.0, damping_Nms_rad=0.0)
        return dataclasses.replace(config, hand=fingertip), push, WallParams(angle_rad=0.0)
    raise ConfigError("probe", name, f"one of {', '.join(PROBES)}")


def run_probe(name: str, *, source: str, stiffness_Nm_rad: float, damping_Nms_rad: float, config: DeviceConfig,
              probe: ProbeParams, passivity: bool, seed: int, observer_velocity: str | None = None) -> RunResult:
    """Run one probe of one point through the haptic loop; returns the loop's result."""
    cfg, intent, wall = _probe_setup(name, config, probe)
    wall = dataclasses.replace(wall, stiffness_Nm_rad=stiffness_Nm_rad, damping_Nms_rad=damping_Nms_rad)
    sc = Scenario("wall", lambda dt: Wall(dt, wall), cfg, intent, probe.duration_s)
    params = LoopParams(velocity=source, shadows=(), observer_velocity=observer_velocity,
                        passivity=PassivityParams(enabled=passivity), safety=SafetyParams(ramp_s=0.0))
    return sc.loop(params, seed=seed).run(probe.duration_s)


def classify(result: RunResult, probe: ProbeParams, name: str, rad_per_count: float) -> ProbeVerdict:
    """The verdict of the module docstring's criterion on one probe's run: stable or unstable
    (telling noise-driven motion apart takes a second run: :func:`run_point`).

    ``rad_per_count`` is one encoder count at the handle (the level's unit).
    """
    angle = result.columns["true_angle_rad"]
    n = len(angle)
    q = n // 4
    early, late = angle[q:2 * q], angle[n - q:]
    a_early, a_late = float(np.std(early)), float(np.std(late))
    dt_windows = (n - q - q) * result.dt_s  # between the windows' centres
    if a_early > 0.0 and a_late > 0.0:
        growth = math.log(a_late / a_early) / dt_windows
    else:
        growth = 0.0 if a_late == a_early else (math.inf if a_late > 0.0 else -math.inf)
    contacts = len(result.contacts.events)
    fault_ticks = int(np.count_nonzero(result.fault_code))
    level = probe.level_counts * rad_per_count
    if contacts > 1:
        reason = "left the wall"
    elif fault_ticks:
        reason = "fault"
    elif result.saturated_ticks:
        reason = "torque saturated"
    elif a_late > level and growth >= probe.min_growth_per_s:
        reason = "growing" if growth > 0.0 else "sustained oscillation"
    else:
        reason = "quiet" if a_late <= level else "decaying"
    verdict = Verdict.STABLE if reason in ("quiet", "decaying") else Verdict.UNSTABLE
    return ProbeVerdict(probe=name, verdict=verdict, reason=reason,
                        amplitude_early_rad=a_early, amplitude_late_rad=a_late, growth_per_s=growth,
                        contacts=contacts, fault_ticks=fault_ticks, saturated_ticks=result.saturated_ticks)


def run_point(task: PointTask) -> PointResult:
    """Run both probes of one point and classify them (the unit of work of a sweep).

    A probe unstable by a growing or sustained oscillation on a device with noisy sensors is run
    again on the :func:`noiseless` device; stable there, it is noisy (module docstring).
    """
    cfg = task.config
    rad_per_count = 2.0 * math.pi / cfg.encoder.counts_per_rev / cfg.mechanism.transmission_ratio
    has_noise = cfg.current_sensor.noise_rms > 0.0 or cfg.voltage_sensor.noise_rms > 0.0
    verdicts = []
    for i, name in enumerate(PROBES):
        run = functools.partial(run_probe, name, source=task.source, stiffness_Nm_rad=task.stiffness_Nm_rad,
                                  damping_Nms_rad=task.damping_Nms_rad, probe=task.probe, passivity=task.passivity,
                                  seed=probe_seed(task.seed, task.index, i), observer_velocity=task.observer_velocity)
        verdict = classify(run(config=cfg), task.probe, name, rad_per_count)
        if has_noise and verdict.reason in _NOISE_REASONS:
            twin = classify(run(config=noiseless(cfg)), task.probe, name, rad_per_count)
            verdict = dataclasses.replace(verdict, amplitude_late_noiseless_rad=twin.amplitude_late_rad)
            if twin.stable:
                verdict = dataclasses.replace(verdict, verdict=Verdict.NOISY, reason="noise-driven")
        verdicts.append(verdict)
    kinds = {v.verdict for v in verdicts}
    point = next(k for k in (Verdict.UNSTABLE, Verdict.NOISY, Verdict.STABLE) if k in kinds)
    return PointResult(source=task.source, stiffness_Nm_rad=task.stiffness_Nm_rad,
                       damping_Nms_rad=task.damping_Nms_rad, index=task.index, verdict=point,
                       probes=tuple(verdicts))


@dataclass(frozen=True)
class MeasuredBound:
    """A bisection's result: the largest K found stable (``None``: not even the floor) and the
    smallest found unstable (N m/rad, ``inf``: none up to the ceiling), the growth rate measured at
    the former (1/s) and the loop runs it took."""

    stable_Nm_rad: float | None
    unstable_Nm_rad: float
    growth_at_stable_per_s: float
    runs: int


def bisect_stiffness(is_stable: Callable[[float], tuple[bool, float]], *, k_start_Nm_rad: float, rtol: float,
                     k_floor_Nm_rad: float, k_ceiling_Nm_rad: float = math.inf) -> MeasuredBound:
    """The largest stable K by bisection: ``is_stable(K) -> (stable, growth_per_s)`` is a loop run.

    From ``k_start_Nm_rad`` the K is doubled or halved until a stable and an unstable K bracket
    the boundary (or the floor is unstable, or the ceiling stable), then the bracket is halved
    geometrically until ``unstable / stable - 1 < rtol``. Assumes the stable K form an interval
    from the floor, as the sampled-data theory has it.

    Raises
    ------
    ConfigError
        For a start, floor or tolerance that is not > 0, or a start outside [floor, ceiling].
    """
    checks.positive("rtol", rtol)
    checks.positive("k_floor_Nm_rad", k_floor_Nm_rad)
    if not k_floor_Nm_rad <= k_start_Nm_rad <= k_ceiling_Nm_rad:
        raise ConfigError("k_start_Nm_rad", k_start_Nm_rad, f"a K from {k_floor_Nm_rad} to {k_ceiling_Nm_rad} N m/rad")
    runs = 0
    lo: float | None = None
    g_lo, hi = math.nan, math.inf
    k = k_start_Nm_rad
    while True:  # bracket
        ok, g = is_stable(k)
        runs += 1
        if ok:
            lo, g_lo = k, g
            if not math.isinf(hi) or k >= k_ceiling_Nm_rad:
                break
            k = min(2.0 * k, k_ceiling_Nm_rad)
        else:
            hi = k
            if lo is not None or k <= k_floor_Nm_rad:
                break
            k = max(0.5 * k, k_floor_Nm_rad)
    while lo is not None and not math.isinf(hi) and hi / lo - 1.0 >= rtol:
        mid = math.sqrt(lo * hi)
        ok, g = is_stable(mid)
        runs += 1
        if ok:
            lo, g_lo = mid, g
        else:
            hi = mid
    return MeasuredBound(stable_Nm_rad=lo, unstable_Nm_rad=hi, growth_at_stable_per_s=g_lo, runs=runs)

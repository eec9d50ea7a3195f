"""Safety: torque saturation, a force ramp at start, and faults that give zero torque.

Faults, checked every tick before anything is rendered, are of two kinds.

*Dangerous* faults: the sample cannot be trusted, or the device is gone.

* ``non-finite sample``: a current or voltage that is NaN or infinite;
* ``device lost``: the device has lost its board (``STATUS_DEVICE_LOST``: a closed port, a pulled
  cable);
* ``encoder jump``: more counts since the last sample than the motor can turn at ``max_speed_rad_s``
  in the time between them (one tick, or longer after a gap in the samples);
* ``current saturated``: a current conversion hit an ADC rail (``Sample.status``);
* ``stale sample``: no fresh sample for longer than ``max_hold_s`` (a board that went silent);
* ``overruns``: more than ``max_overruns`` missed deadlines within the last second (real time);
* ``non-finite command``: the torque to be written is NaN or infinite.

A dangerous fault gives zero torque on the tick it is detected, and is recorded as an event at
its onset. Recovery policy: the faulty sample is not given to the estimators, which are reset and
restart from the next good sample; torque stays at zero until ``hold_s`` has passed without any
fault (time for the estimators to settle again), then ramps in over ``ramp_s``, as at start. An
encoder jump is the exception: after it the count no longer says where the handle is, so the
torque stays at zero until the loop is reset (the device must be homed again); the check goes
on comparing each sample with the one before, so the latch is one fault event, not one per
tick.

*Transient* faults: ``late sample``, a sample time not after the previous one (a frame late or
missing, or refused over a link for an impossible clock step: the device gives its last sample
again), for at most ``max_hold_s`` in a row. The loop
holds the last good sample's rendering through it (:attr:`Fault.transient`): the estimators keep
their state and their last speed, the scene's torque is the last one rendered, the passivity
controller and the limits act on it as on any tick, and there is no hold or ramp afterwards.
Each onset is an event. Past ``max_hold_s`` it is a ``stale sample``, dangerous. Real links are
late now and then (a USB adapter, a busy host); a device that held the last force for a few
ticks and cut it only when the link is really gone behaves as the devices users know, and as
a board's own watchdog does. Nothing here raises.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

from estimation import STATUS_CURRENT_SATURATED, STATUS_DEVICE_LOST, Sample, checks

__all__ = ["Fault", "SafetyParams", "SafetySupervisor"]


class Fault(enum.IntEnum):
    """Fault kinds; 0 is no fault."""

    NONE = 0
    NON_FINITE_SAMPLE = 1
    ENCODER_JUMP = 2
    CURRENT_SATURATED = 3
    STALE_SAMPLE = 4
    OVERRUNS = 5
    NON_FINITE_COMMAND = 6
    LATE_SAMPLE = 7
    DEVICE_LOST = 8

    @property
    def label(self) -> str:
        return self.name.lower().replace("_", " ")

    @property
    def transient(self) -> bool:
        """Whether the loop holds its last good rendering through this fault (module docstring)."""
        return self is Fault.LATE_SAMPLE


@dataclass(frozen=True, kw_only=True)
class SafetyParams:
    """Safety settings.

    Attributes
    ----------
    ramp_s : float
        Time over which the torque ramps from zero at start and after a fault, s (>= 0).
    hold_s : float
        Fault-free time before torque comes back after a fault, s (>= 0).
    max_speed_rad_s : float
        Fastest physically possible motor speed, rad/s, for the encoder-jump check (> 0).
    max_overruns : int
        Missed deadlines tolerated within one second of ticks (integer >= 0).
    max_hold_s : float
        Longest run of late samples the loop holds its last rendering through, s (>= 0; 0 makes
        every late sample a stale one). Default 5 ms: 5 ticks at 1 kHz; over a link the first
        waits up to the link's timeout (3 ms) for its frame and each of the others a period, so
        at most 7 ms of the host's time, well within a board's 50 ms watchdog; a handle at
        1 rad/s moves 5 mrad in it, a tenth of a soft wall's penetration.
    """

    ramp_s: float = 0.1
    hold_s: float = 0.05
    max_speed_rad_s: float = 1500.0
    max_overruns: int = 20
    max_hold_s: float = 0.005

    def __post_init__(self) -> None:
        checks.non_negative("ramp_s", self.ramp_s)
        checks.non_negative("hold_s", self.hold_s)
        checks.positive("max_speed_rad_s", self.max_speed_rad_s)
        checks.integer_at_least("max_overruns", self.max_overruns, 0)
        checks.non_negative("max_hold_s", self.max_hold_s)


class SafetySupervisor:
    """Checks samples and commands, and owns the ramp and the fault state (module docstring).

    Parameters
    ----------
    params : SafetyParams
        The settings.
    dt_s : float
        Tick period, s.
    counts_per_rev : int
        Encoder resolution, for the jump threshold.
    torque_limit_Nm : float
        Saturation of the handle torque, N m (the driver's current limit through K and the ratio).
    """

    def __init__(self, params: SafetyParams, dt_s: float, counts_per_rev: int, torque_limit_Nm: float) -> None:
        self.params = params
        # counts per second at the fastest speed; a jump is more than that over the time elapsed, plus one
        self._max_rate = params.max_speed_rad_s * counts_per_rev / (2.0 * math.pi)
        self._dt = dt_s
        self._limit = torque_limit_Nm
        self._ramp_ticks = max(1, round(params.ramp_s / dt_s))
        self._hold_ticks = round(params.hold_s / dt_s)
        self._window = max(1, round(1.0 / dt_s))
        self._max_late = round(params.max_hold_s / dt_s)
        self.reset()

    def reset(self) -> None:
        self._prev_t = -math.inf
        self._prev_counts = 0
        self._started = False
        self._ramp_tick = 0
        self._clear_ticks = self._hold_ticks  # ticks without a fault since the last one
        self._overrun_ticks: deque[int] = deque()
        self._lost_position = False
        self._late = 0  # late samples in a row
        #: Ticks whose torque was clipped at the limit.
        self.saturated_ticks = 0
        #: Ticks held through a transient fault.
        self.held_ticks = 0

    def check_sample(self, sample: Sample) -> Fault:
        """The fault this sample shows, or ``Fault.NONE``."""
        fault = Fault.NONE
        i, v = sample.current_A, sample.voltage_V
        if sample.status & STATUS_DEVICE_LOST:
            fault = Fault.DEVICE_LOST
        elif not (math.isfinite(i) and math.isfinite(v) and math.isfinite(sample.t_s)):
            fault = Fault.NON_FINITE_SAMPLE
        elif sample.t_s <= self._prev_t:
            self._late += 1
            if self._late <= self._max_late:
                self.held_ticks += 1
                return Fault.LATE_SAMPLE
            fault = Fault.STALE_SAMPLE
        # more than ceil(rate elapsed) + 1 counts: for integer counts, at least rate elapsed + 2
        elif self._started and abs(sample.counts - self._prev_counts) - 2 >= self._max_rate * max(
                self._dt, sample.t_s - self._prev_t):
            fault = Fault.ENCODER_JUMP
        elif sample.status & STATUS_CURRENT_SATURATED:
            fault = Fault.CURRENT_SATURATED
        if fault is not Fault.STALE_SAMPLE:
            self._late = 0
        if fault is not Fault.STALE_SAMPLE and math.isfinite(sample.t_s):
            self._prev_t = sample.t_s
        self._prev_counts = sample.counts
        self._started = True
        return fault

    def check_overrun(self, tick: int, overran: bool) -> Fault:
        """Record an overrun on ``tick``; ``Fault.OVERRUNS`` when too many fell in the last second."""
        if not overran:
            return Fault.NONE
        window = self._overrun_ticks
        window.append(tick)
        while window and window[0] <= tick - self._window:
            window.popleft()
        return Fault.OVERRUNS if len(window) > self.params.max_overruns else Fault.NONE

    def command(self, fault: Fault, torque_Nm: float) -> tuple[float, Fault]:
        """The torque to write for this tick, and the fault it was refused for (if any)."""
        if fault is Fault.NONE and not math.isfinite(torque_Nm):
            fault = Fault.NON_FINITE_COMMAND
        if fault is not Fault.NONE:
            self._clear_ticks = 0
            self._ramp_tick = 0
            if fault is Fault.ENCODER_JUMP:
                self._lost_position = True
            return 0.0, fault
        if self._lost_position:
            return 0.0, Fault.NONE
        if self._clear_ticks < self._hold_ticks:
            self._clear_ticks += 1
            return 0.0, Fault.NONE
        if self._ramp_tick < self._ramp_ticks:
            self._ramp_tick += 1
            torque_Nm *= self._ramp_tick / self._ramp_ticks
        limit = self._limit
        if torque_Nm > limit:
            self.saturated_ticks += 1
            return limit, Fault.NONE
        if torque_Nm < -limit:
            self.saturated_ticks += 1
            return -limit, Fault.NONE
        return torque_Nm, Fault.NONE

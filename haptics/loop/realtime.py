"""The real-time settings of a process that runs a loop: priority, locked memory, CPU.

What a Linux host needs to keep a 1 to 10 kHz loop on time, as ros2_control's controller manager
sets them (``thread_priority``, ``lock_memory``, ``cpu_affinity``):

- *Priority*: the ``SCHED_FIFO`` policy at a priority from 1 to 99, so no ordinary process
  preempts the loop. It needs the privilege (root, ``CAP_SYS_NICE``, or an ``RLIMIT_RTPRIO`` of
  at least the priority).
- *Locked memory*: ``mlockall(MCL_CURRENT | MCL_FUTURE)``, every page the process has mapped
  faulted in and kept in RAM, and every later mapping too, so no tick waits for a page fault.
  It needs ``RLIMIT_MEMLOCK`` above the process's size or ``CAP_IPC_LOCK``.
- *CPU*: the process pinned to one CPU (``sched_setaffinity``), best one that the kernel keeps
  free of other work (``isolcpus``); the loop then never migrates.

:class:`RealtimeSession` applies them for the length of a run and restores the process's own on
the way out. A setting that cannot be applied refuses the run with one line naming it
(:class:`~estimation.errors.ConfigError`), unless ``best_effort`` asks for a run with what could
be applied, the rest listed as refused. :meth:`RealtimeSession.report` says what was in force
and warns of what will cut into the loop: the kernel's real-time throttling (a ``SCHED_FIFO``
task that uses more than ``sched_rt_runtime_us`` of every ``sched_rt_period_us`` is stopped for
the rest of the period), and a machine whose load exceeds its CPUs.

:func:`calibrate_rate` tells, before a real-time run, whether the machine can hold its rate: a
short lockstep run of a twin of the loop gives the tick's mean execution time and the mean time a
tick costs with everything between ticks (the shadow estimators), the pacer's wake-up
calibration the spin margin; a rate whose tick and margin, or whose mean cost, do not fit in its
period is reported as such instead of being discovered by overruns.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from estimation.errors import ConfigError
from haptics.loop.pacing import calibrate_wakeup
from haptics.loop.skeleton import LoopResult, TickLoop

__all__ = ["CALIBRATION_S", "RateCalibration", "RealtimeParams", "RealtimeSession", "calibrate_rate",
           "rt_throttling"]

#: Length of :func:`calibrate_rate`'s lockstep run, s.
CALIBRATION_S = 0.2

_MCL_CURRENT, _MCL_FUTURE = 1, 2
_PROC_SCHED = Path("/proc/sys/kernel")


@dataclass(frozen=True, kw_only=True)
class RealtimeParams:
    """The real-time settings of a run (module docstring).

    Attributes
    ----------
    priority : int
        ``SCHED_FIFO`` priority, 1 to 99; 0 keeps the normal scheduling.
    lock_memory : bool
        Lock every page of the process in RAM, faulted in before the first tick.
    cpu : int or None
        The CPU to pin the process to (one of those it may run on); ``None`` leaves it free.
    best_effort : bool
        Run with what could be applied instead of refusing the run.
    """

    priority: int = 0
    lock_memory: bool = False
    cpu: int | None = None
    best_effort: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.priority, bool) or not isinstance(self.priority, int) or not 0 <= self.priority <= 99:
            raise ConfigError("rt_priority", self.priority, "an integer from 0 (normal scheduling) to 99")
        if self.cpu is not None:
            allowed = sorted(os.sched_getaffinity(0))
            if isinstance(self.cpu, bool) or not isinstance(self.cpu, int) or self.cpu not in allowed:
                raise ConfigError("cpu", self.cpu, f"one of the CPUs this process may run on: {allowed}")

    @property
    def any(self) -> bool:
        """Whether any setting is asked for."""
        return bool(self.priority or self.lock_memory or self.cpu is not None)


def rt_throttling() -> tuple[int, int] | None:
    """The kernel's real-time throttling, ``(runtime_us, period_us)``: a ``SCHED_FIFO`` task may
    run ``runtime_us`` of every ``period_us``; ``None`` when there is none (``runtime_us`` -1) or
    the kernel does not say."""
    try:
        runtime = int((_PROC_SCHED / "sched_rt_runtime_us").read_text())
        period = int((_PROC_SCHED / "sched_rt_period_us").read_text())
    except (OSError, ValueError):
        return None
    return None if runtime < 0 or runtime >= period else (runtime, period)


class RealtimeSession:
    """The real-time settings in force for a run: ``with RealtimeSession(params) as rt:``.

    Entering applies ``params`` (priority, then CPU, then locked memory, so that the pages are
    faulted in where the loop runs); leaving restores the policy, the CPUs and unlocks the memory.

    Raises
    ------
    ConfigError
        On entering, for the first setting that cannot be applied (key ``rt_priority``,
        ``lock_memory`` or ``cpu``), unless ``params.best_effort``.
    """

    def __init__(self, params: RealtimeParams) -> None:
        self.params = params
        #: The settings applied, by name.
        self.applied: dict[str, Any] = {}
        #: The settings that could not be applied, by name, with why.
        self.refused: dict[str, str] = {}
        self._policy: tuple[int, int] | None = None
        self._affinity: set[int] | None = None
        self._locked = False

    def __enter__(self) -> RealtimeSession:
        p = self.params
        try:
            if p.priority:
                self._set_priority(p.priority)
            if p.cpu is not None:
                self._set_cpu(p.cpu)
            if p.lock_memory:
                self._lock_memory()
        except BaseException:
            self._restore()
            raise
        return self

    def __exit__(self, *_exc: object) -> None:
        self._restore()

    def _refuse(self, key: str, value: object, why: str) -> None:
        if not self.params.best_effort:
            raise ConfigError(key, value, f"{why}; --rt-best-effort runs without it")
        self.refused[key] = why

    def _set_priority(self, priority: int) -> None:
        previous = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError:
            self._refuse("rt_priority", priority, "the privilege to run SCHED_FIFO (root, CAP_SYS_NICE or "
                         "an RLIMIT_RTPRIO of at least the priority)")
            return
        self._policy = previous
        self.applied["rt_priority"] = priority

    def _set_cpu(self, cpu: int) -> None:
        previous = os.sched_getaffinity(0)
        try:
            os.sched_setaffinity(0, {cpu})
        except OSError as error:
            self._refuse("cpu", cpu, f"a CPU the process may be pinned to ({error.strerror})")
            return
        self._affinity = previous
        self.applied["cpu"] = cpu

    def _lock_memory(self) -> None:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
            self._refuse("lock_memory", True, "memory that may be locked (mlockall: "
                         f"{os.strerror(ctypes.get_errno())}; raise RLIMIT_MEMLOCK or give CAP_IPC_LOCK)")
            return
        self._locked = True
        self.applied["lock_memory"] = True

    def _restore(self) -> None:
        if self._locked:
            ctypes.CDLL(ctypes.util.find_library("c")).munlockall()
            self._locked = False
        if self._affinity is not None:
            os.sched_setaffinity(0, self._affinity)
            self._affinity = None
        if self._policy is not None:
            policy, priority = self._policy
            os.sched_setscheduler(0, policy, os.sched_param(priority))
            self._policy = None

    def refusals(self) -> list[str]:
        """One line per setting refused (with ``best_effort``): ``KEY not applied: WHY``."""
        return [f"{key} not applied: {why}" for key, why in self.refused.items()]

    def report(self, duty: float | None = None) -> dict[str, Any]:
        """What was in force, what was refused, and warnings.

        Parameters
        ----------
        duty : float, optional
            The share of each period the loop keeps the CPU (its work and its spin, from the
            pacer's calibration); with a real-time priority, a duty above the kernel's throttling
            share is warned of.
        """
        warnings = []
        throttling = rt_throttling()
        if "rt_priority" in self.applied and throttling is not None and duty is not None:
            share = throttling[0] / throttling[1]
            if duty >= share:
                warnings.append(f"the loop keeps the CPU {duty:.0%} of each period, more than the kernel's real-time "
                                f"throttling allows ({throttling[0]} of every {throttling[1]} us): it will be stopped "
                                "for the rest of each throttling period")
        cpus = len(os.sched_getaffinity(0))
        load = os.getloadavg()[0]
        if load > cpus:
            warnings.append(f"the machine's load average {load:.1f} exceeds the {cpus} CPU(s) the loop may run on: "
                            "other work will take CPU time from it" + ("" if "rt_priority" in self.applied else
                                                                       " (a real-time priority would keep it first)"))
        return {"applied": dict(self.applied), "refused": dict(self.refused),
                "rt_throttling_us": None if throttling is None else list(throttling), "warnings": warnings}


@dataclass(frozen=True)
class RateCalibration:
    """Whether a loop's rate can be held here (:func:`calibrate_rate`).

    Attributes
    ----------
    period_us : float
        The loop's period.
    tick_mean_us : float
        Mean execution time of the tick in the calibration run (a mean, not a high percentile: a
        preemption now and then is a late tick, not a rate the machine cannot hold).
    per_tick_us : float
        Mean time per tick of the calibration run, the work between ticks included.
    spin_margin_us : float
        The pacer's calibrated spin margin.
    wakeup_p99_us : float
        The 99th percentile of the calibration's wake-ups' lateness: a margin of the whole period
        means sleeps woke a period late or more, a machine too loaded for the rate under the
        process's scheduling (the spinning pacer would be preempted as long).
    holds : bool
        Whether the tick and the margin, and the mean cost, fit in the period.
    """

    period_us: float
    tick_mean_us: float
    per_tick_us: float
    spin_margin_us: float
    wakeup_p99_us: float
    holds: bool

    def describe(self) -> str:
        """One line: the rate and why it can or cannot be held."""
        rate = 1e6 / self.period_us
        verdict = "can be held" if self.holds else "cannot be held here"
        sign = "<=" if self.holds else ">"
        late = (f" (sleeps woke up to {self.wakeup_p99_us:.0f} us late, p99: a period or more)"
                if self.spin_margin_us >= self.period_us else "")
        return (f"{rate:g} Hz {verdict}: a tick takes {self.tick_mean_us:.0f} us (mean of a {CALIBRATION_S:g} s "
                f"calibration) + a {self.spin_margin_us:.0f} us wake-up margin{late}, and {self.per_tick_us:.0f} us "
                f"on average with the work between ticks; {sign} the {self.period_us:g} us period")


def calibrate_rate(twin: TickLoop[LoopResult]) -> RateCalibration:
    """Run ``twin`` (a loop like the one to be run in real time, on a device of its own, in
    lockstep) for :data:`CALIBRATION_S` and calibrate the pacer's wake-up under the process's
    scheduling as it is now (call it inside the run's :class:`RealtimeSession`)."""
    period_ns = round(twin.dt_s * 1e9)
    started = time.perf_counter_ns()
    result = twin.run(CALIBRATION_S)
    per_tick_us = (time.perf_counter_ns() - started) / result.ticks / 1e3
    tick_mean_us = result.timing["execution_us"]["mean"]
    wakeup = calibrate_wakeup(period_ns)
    spin_us = wakeup.spin_ns / 1e3
    period_us = period_ns / 1e3
    holds = tick_mean_us + spin_us <= period_us and per_tick_us <= period_us
    return RateCalibration(period_us, tick_mean_us, per_tick_us, spin_us, wakeup.p99_late_ns / 1e3, holds)

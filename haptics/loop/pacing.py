"""Loop pacing and timing telemetry, as ros2_control keeps them.

Lockstep: ticks run back to back, as fast as the work allows (a simulated device).
Real time: tick k starts on a period boundary of a steady clock (``time.perf_counter_ns``,
``CLOCK_MONOTONIC``). The wait sleeps to an absolute deadline (CPython's ``time.sleep`` is
``clock_nanosleep`` on ``CLOCK_MONOTONIC`` with ``TIMER_ABSTIME``) a *spin margin* before the
boundary, and spins on the clock for the rest. The margin is calibrated when the pacer starts
(:func:`calibrate_wakeup`): 200 sleeps of one period each, the margin the 99th percentile of how
late they woke plus 10 us, at most one period. Under ``SCHED_FIFO`` a sleep wakes within tens of
microseconds, so the loop gives the CPU back for most of each period (and stays clear of the
kernel's real-time throttling); on a loaded machine with normal scheduling a sleep can wake a
millisecond late, and the margin grows to spin the whole period, which holds the boundary best
there.

Missed periods: a tick whose work ends after the boundary it should have ended by is an
*overrun*. The periods it overlapped are skipped, not caught up: the next tick starts on the
first boundary after the overrun ended, and the tick index still advances by one per tick run
(the device's time is its own ticks, ``tick * dt``). Overruns and skipped periods are counted.

A device with its own clock (a board over a link, ``device_clock``): the device's read blocks
until its next frame, so the board's clock paces the ticks and the pacer never waits. An overrun
is then a tick whose work outlasts the period (the next frame is already waiting).

Telemetry per tick: the execution time (start of the tick's work, once its sample is in hand, to
its end) and the period (start to start), in ns, into preallocated lists. The summary gives their
statistics, the longest period, the periods over 1.5 and 2 times nominal, and a histogram of the
periods.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Background", "Pacer", "WakeupCalibration", "calibrate_wakeup", "timing_summary"]

#: Work between ticks: ``background(rows, until_ns)`` processes stored rows up to ``rows``,
#: stopping before ``until_ns`` (``time.perf_counter_ns``), or all of them for ``None``.
Background = Callable[[int, int | None], None]

#: Sleeps measured by :func:`calibrate_wakeup`.
CALIBRATION_SLEEPS = 200
#: Added to the calibrated wake-up latency, ns: the clock reads and the return from the sleep.
_SPIN_GUARD_NS = 10_000
#: The period histogram's bins: this many per nominal period, up to 3 periods (and one above).
_BINS_PER_PERIOD, _HISTOGRAM_PERIODS = 20, 3


@dataclass(frozen=True)
class WakeupCalibration:
    """How late sleeps to an absolute deadline woke (:func:`calibrate_wakeup`), and the spin
    margin the pacer keeps from it.

    Attributes
    ----------
    p99_late_ns, max_late_ns : int
        99th percentile and largest lateness of the wake-ups, ns.
    spin_ns : int
        The margin before each boundary the pacer spins instead of sleeping, ns.
    """

    p99_late_ns: int
    max_late_ns: int
    spin_ns: int


def calibrate_wakeup(period_ns: int, sleeps: int = CALIBRATION_SLEEPS) -> WakeupCalibration:
    """Measure the wake-up latency of ``sleeps`` sleeps of one period each, under the process's
    scheduling as it is now, and the spin margin: the 99th percentile plus 10 us, at most the
    period."""
    late = np.empty(sleeps, dtype=np.int64)
    for i in range(sleeps):
        deadline = time.perf_counter_ns() + period_ns
        time.sleep(period_ns * 1e-9)
        late[i] = time.perf_counter_ns() - deadline
    p99 = int(np.percentile(late, 99))
    return WakeupCalibration(p99, int(late.max()), min(period_ns, max(p99, 0) + _SPIN_GUARD_NS))


class Pacer:
    """Paces ``n`` ticks at ``period_ns`` (real time), back to back (lockstep), or on the device's
    own clock (``device_clock``: no wait here; ``realtime`` is then ignored)."""

    def __init__(self, period_ns: int, n: int, *, realtime: bool, device_clock: bool = False,
                 background: Background | None = None) -> None:
        self.period_ns = period_ns
        self.background = background
        self.realtime = realtime and not device_clock
        self.device_clock = device_clock
        self.exec_ns = [0] * n
        self.period_actual_ns = [0] * n
        self.overruns = 0
        self.skipped_periods = 0
        #: The wake-up calibration of a real-time run (made by :meth:`start`).
        self.wakeup: WakeupCalibration | None = None
        self._spin_ns = period_ns
        self._background_margin_ns = _SPIN_GUARD_NS

    def calibrate(self) -> None:
        """In real time, calibrate the spin margin (some :data:`CALIBRATION_SLEEPS` periods of
        sleeping); call it before the device starts streaming (a board's frames would pile up
        meanwhile)."""
        if self.realtime:
            self.wakeup = calibrate_wakeup(self.period_ns)
            self._spin_ns = self.wakeup.spin_ns
            # the background stops where the sleep would start; when the pacer never sleeps (a
            # margin of the whole period), it may use the spin, up to the guard before the boundary
            self._background_margin_ns = self._spin_ns if self._spin_ns < self.period_ns else _SPIN_GUARD_NS

    def start(self) -> None:
        """Call just before the first tick (after :meth:`calibrate`): the first period starts now."""
        now = time.perf_counter_ns()
        self._prev_start = now
        self._deadline = now + self.period_ns

    def begin(self, k: int) -> int:
        """Mark the start of tick ``k``'s work; returns the start time, ns."""
        now = time.perf_counter_ns()
        self.period_actual_ns[k] = now - self._prev_start if k else 0
        self._prev_start = now
        return now

    def end(self, k: int, started_ns: int) -> bool:
        """Mark the end of tick ``k``'s work, run the background (in real time until the spin
        margin before the next boundary, else on every row), wait for the next boundary (real
        time); returns whether the tick overran its deadline."""
        now = time.perf_counter_ns()
        self.exec_ns[k] = now - started_ns
        background = self.background
        if not self.realtime:
            if background is not None:
                background(k + 1, None)
            if not self.device_clock:
                return False
            overran = now - started_ns > self.period_ns
            self.overruns += overran
            return overran
        period = self.period_ns
        overran = now > self._deadline
        if overran:
            skipped = (now - self._deadline) // period + 1
            self.overruns += 1
            self.skipped_periods += skipped
            self._deadline += skipped * period
        deadline = self._deadline
        if background is not None:
            background(k + 1, deadline - self._background_margin_ns)
            now = time.perf_counter_ns()
        remaining = deadline - now
        if remaining > self._spin_ns:
            time.sleep((remaining - self._spin_ns) * 1e-9)
        while time.perf_counter_ns() < deadline:
            pass
        self._deadline = deadline + period
        return overran


def _stats_us(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {"min": 0.0, "mean": 0.0, "p99": 0.0, "max": 0.0}
    us = values / 1e3
    return {"min": round(float(us.min()), 3), "mean": round(float(us.mean()), 3),
            "p99": round(float(np.percentile(us, 99)), 3), "max": round(float(us.max()), 3)}


def _periods(period_ns: np.ndarray, nominal_ns: int) -> dict[str, Any]:
    """The period's p99 error from nominal, the longest period, the periods over 1.5 and 2 times
    nominal, and the histogram: ``bin_us`` wide bins from 0, the last one for every longer
    period."""
    width = nominal_ns / _BINS_PER_PERIOD
    bins = _BINS_PER_PERIOD * _HISTOGRAM_PERIODS
    counts = np.bincount(np.minimum(period_ns // width, bins).astype(np.int64), minlength=bins + 1)
    return {"period_error_p99_us": round(float(np.percentile(np.abs(period_ns - nominal_ns), 99)) / 1e3, 3),
            "longest_period_us": round(float(period_ns.max()) / 1e3, 3),
            "periods_over_1_5x": int(np.count_nonzero(period_ns > 1.5 * nominal_ns)),
            "periods_over_2x": int(np.count_nonzero(period_ns > 2 * nominal_ns)),
            "period_histogram": {"bin_us": round(width / 1e3, 3), "counts": counts.tolist()}}


def timing_summary(pacer: Pacer, ticks: int) -> dict[str, Any]:
    """min/mean/p99/max of execution time and period (us), overruns, skipped periods; in real time
    (host or device clock) the period's p99 error from nominal, its longest, the periods over 1.5
    and 2 times nominal and their histogram (:func:`_periods`); on the host clock the wake-up
    calibration and the loop's duty (the share of each period it keeps the CPU: its mean work and
    its spin margin)."""
    exec_ns = np.asarray(pacer.exec_ns[:ticks], dtype=np.float64)
    period_ns = np.asarray(pacer.period_actual_ns[1:ticks], dtype=np.float64)
    summary: dict[str, Any] = {
        "mode": "board" if pacer.device_clock else ("realtime" if pacer.realtime else "lockstep"),
        "nominal_period_us": pacer.period_ns / 1e3,
        "execution_us": _stats_us(exec_ns),
        "period_us": _stats_us(period_ns),
        "overruns": pacer.overruns,
        "skipped_periods": pacer.skipped_periods,
    }
    if (pacer.realtime or pacer.device_clock) and period_ns.size:
        summary.update(_periods(period_ns, pacer.period_ns))
    wakeup = pacer.wakeup
    if wakeup is not None:
        summary["wakeup_us"] = {"p99_late": wakeup.p99_late_ns / 1e3, "max_late": wakeup.max_late_ns / 1e3,
                                "spin_margin": wakeup.spin_ns / 1e3}
        if exec_ns.size:
            summary["duty"] = round(min(1.0, (float(exec_ns.mean()) + wakeup.spin_ns) / pacer.period_ns), 4)
    return summary

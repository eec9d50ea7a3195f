"""The run skeleton every loop shares, rotary or planar: what a run does around its ticks.

:class:`TickLoop` owns the run: the run's length checked, the pacer made, the recorder guarded,
the garbage collector held off, the device reset last before the first tick, the ticks paced,
and on the way out, whatever ends the run, the device stopped (zero command), the collector
restored, the contact trackers closed and the recording finished. A loop (the rotary
:class:`~haptics.loop.rotary.HapticLoop`, the planar :class:`~haptics.planar.loop.PlanarLoop`)
says only what is its own: :meth:`TickLoop._prepare` resets its parts, preallocates its columns,
starts its recorder and returns a :class:`PreparedRun`, the tick (a closure over the run's
locals) and how the run's result is made.

One rule for the sample against the pacer: the tick starts with its sample in hand. The device
is read first (a device with its own clock, a board, blocks there until its next frame, which
paces the loop), then the pacer marks the tick's start; the execution time runs from there to
the end of the tick's stores.

Work that need not be in the tick (the shadow estimators) is the run's *background*
(:attr:`PreparedRun.background`): the pacer runs it between ticks, outside their execution time.

Per tick the skeleton adds one call (the tick) and the pacer's clock reads; it allocates nothing.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from estimation import Sample
from haptics.device.interface import Device
from haptics.loop.contacts import ContactTracker
from haptics.loop.guard import GuardedRecorder, RunRecorder, hold_collector, release_collector, tick_count
from haptics.loop.pacing import Background, Pacer, timing_summary
from haptics.loop.params import LoopParams, device_clock
from haptics.loop.safety import Fault

__all__ = ["FaultLatch", "LoopResult", "PreparedRun", "Tick", "TickLoop", "columns", "filled"]

R = TypeVar("R")

#: One tick: ``tick(k, samples, overran)``, ``samples`` the device's read, ``overran`` whether
#: the previous tick overran its period.
Tick = Callable[[int, tuple[Sample, ...], bool], None]


@dataclass(frozen=True)
class PreparedRun(Generic[R]):
    """A run made ready by :meth:`TickLoop._prepare`.

    Attributes
    ----------
    tick : Tick
        The tick, a closure over the run's preallocated columns and parts.
    trackers : tuple of ContactTracker
        The contact trackers to close when the run ends.
    result : callable
        ``result(ticks, timing)``: the run's result from its first ``ticks`` ticks and the
        pacer's timing summary.
    background : callable, optional
        Work on the stored rows that may run between ticks (the shadow estimators,
        :class:`~haptics.loop.shadows.ShadowBank`): the pacer gives it the time before each
        period (:class:`~haptics.loop.pacing.Pacer`), and the run calls it once more for every
        row before the trackers close and the recording finishes.
    """

    tick: Tick
    trackers: tuple[ContactTracker, ...]
    result: Callable[[int, dict[str, Any]], R]
    background: Background | None = None


class FaultLatch:
    """The faults of a run, one event per onset: :meth:`note` each tick's fault; a fault that
    lasts several ticks is recorded once, at its first tick.

    Attributes
    ----------
    events : list of (int, Fault)
        ``(tick, fault)`` per onset, filled as the run goes (a recorder reads it as it grows).
    """

    __slots__ = ("active", "events")

    def __init__(self) -> None:
        self.events: list[tuple[int, Fault]] = []
        self.active = Fault.NONE

    def note(self, k: int, fault: Fault) -> None:
        """Tick ``k`` ended with ``fault`` (``Fault.NONE`` for none)."""
        if fault is not self.active:
            if fault is not Fault.NONE:
                self.events.append((k, fault))
            self.active = fault


def columns(names: Sequence[str], n: int) -> dict[str, list[float]]:
    """Preallocated columns of ``n`` rows by name (Python lists: a list store costs a fifth of a
    numpy one; made arrays at the end by :func:`filled`)."""
    return {name: [0.0] * n for name in names}


def filled(cols: dict[str, list], names: Sequence[str], ticks: int,
           dtype: type[np.generic] | None = None) -> dict[str, NDArray[Any]]:
    """The first ``ticks`` rows of the columns ``names`` as arrays, of ``dtype`` (``None``: as
    numpy infers it from the values: int64 for a link's integer columns)."""
    return {name: np.array(cols[name][:ticks], dtype=dtype) for name in names}


@dataclass(kw_only=True)
class LoopResult:
    """What one run produced, whatever the device.

    Attributes
    ----------
    scene : str
        The scene's name.
    params : LoopParams
        How the loop ran.
    ticks : int
        Ticks run (fewer than asked when the run was stopped).
    dt_s : float
        The tick, s.
    columns : dict of str to ndarray
        The loop's columns by name, one row per tick (the module of each loop lists them).
    counts : ndarray of int64
        The encoder counts, per tick (and axis).
    fault_code : ndarray of int8
        Each tick's :class:`~haptics.loop.safety.Fault` code, 0 for none.
    speeds : dict of str to ndarray
        Each estimator's speed, rad/s at the handle (joint), per tick (and axis).
    faults : list of (int, Fault)
        ``(tick, fault)`` per fault onset.
    contacts : ContactTracker
        The run's contact events.
    timing : dict
        The pacer's timing summary (:func:`haptics.loop.pacing.timing_summary`).
    saturated_ticks : int
        Ticks whose torque safety saturated.
    recording_error : str
        Why recording stopped during the run ("" if it did not).
    """

    scene: str
    params: LoopParams
    ticks: int
    dt_s: float
    columns: dict[str, NDArray[Any]]
    counts: NDArray[np.int64]
    fault_code: NDArray[np.int8]
    speeds: dict[str, NDArray[np.float64]]
    faults: list[tuple[int, Fault]]
    contacts: ContactTracker
    timing: dict[str, Any]
    saturated_ticks: int
    recording_error: str = ""

    def describe_scene(self, report: Mapping[str, Any]) -> list[str]:
        """The summary's ``scene_report`` as lines of text (none for a scene that reports nothing)."""
        return []


class TickLoop(ABC, Generic[R]):
    """A loop's run around its ticks (module docstring).

    Parameters
    ----------
    device : Device
        The device the ticks read and write.
    params : LoopParams
        How the loop runs (its pacing among them).
    dt_s : float
        The tick, s.
    recorder : RunRecorder, optional
        Records the runs (the loop starts it with its columns in :meth:`_prepare`); its failure
        stops the recording, never the run.
    """

    def __init__(self, device: Device, params: LoopParams, dt_s: float, recorder: RunRecorder | None) -> None:
        self.device = device
        self.params = params
        self.dt_s = dt_s
        self.recorder = recorder
        self._device_clock = device_clock(params, device)
        #: Why recording stopped during the last run ("" if it did not); the run went on.
        self.recording_error = ""
        self._stop = [False]

    def request_stop(self) -> None:
        """End the running :meth:`run` after its current tick (safe from a signal handler)."""
        self._stop[0] = True

    @abstractmethod
    def _prepare(self, n: int) -> PreparedRun[R]:
        """Reset the loop's parts, preallocate ``n`` rows of columns, start the recorder and
        return the run's tick and result."""

    def run(self, duration_s: float) -> R:
        """Run ``duration_s`` of ticks from the device's and the scene's initial state."""
        n = tick_count(duration_s, self.dt_s)
        self.recording_error = ""
        prepared = self._prepare(n)
        pacer = Pacer(round(self.dt_s * 1e9), n, realtime=self.params.realtime, device_clock=self._device_clock,
                      background=prepared.background)
        device, tick = self.device, prepared.tick
        guard = None if self.recorder is None else GuardedRecorder(self.recorder)
        record = None if guard is None else guard.tick
        stop = self._stop
        stop[0] = False
        ticks = 0
        overran = False
        collector = hold_collector()
        try:
            # the pacer's calibration first, the device's restart last before the first tick: a
            # board starts streaming at its restart
            pacer.calibrate()
            device.reset()
            read, begin, end = device.read, pacer.begin, pacer.end
            pacer.start()
            for k in range(n):
                if stop[0]:
                    break
                # the tick starts with its sample in hand (a device with its own clock blocks in read)
                samples = read()
                started = begin(k)
                tick(k, samples, overran)
                ticks = k + 1
                if record is not None:
                    record(k)
                overran = end(k, started)
        finally:
            device.stop()
            if prepared.background is not None:
                prepared.background(ticks, None)
            release_collector(collector)
            for tracker in prepared.trackers:
                tracker.finish(ticks)
            timing = timing_summary(pacer, ticks)
            if guard is not None:
                guard.finish(ticks, timing)
                self.recording_error = guard.error
        return prepared.result(ticks, timing)

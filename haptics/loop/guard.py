"""What every loop's run does around its ticks, rotary or planar: the run's length checked, the
garbage collector held off while the ticks run, and a recorder whose failure (a full disk) stops
the recording, not the device.
"""

from __future__ import annotations

import gc
import math
from typing import Any, Protocol

from estimation.errors import ConfigError

__all__ = ["GuardedRecorder", "RunRecorder", "hold_collector", "release_collector", "tick_count"]


#: The most ticks one run may have: a run keeps every tick's columns in memory (about 400 bytes a
#: tick for the rotary loop with every shadow), 3.6 million ticks are 1 h at 1 kHz and about 1.4 GB.
MAX_TICKS = 3_600_000


def tick_count(duration_s: float, dt_s: float) -> int:
    """The number of ticks of ``dt_s`` in ``duration_s``.

    Raises
    ------
    ConfigError
        (key ``duration``) unless ``duration_s`` is a positive number of at least one tick and at
        most :data:`MAX_TICKS`.
    """
    if isinstance(duration_s, bool) or not (isinstance(duration_s, int | float) and math.isfinite(duration_s)
                                            and duration_s > 0):
        raise ConfigError("duration", duration_s, "a positive number of seconds")
    ticks = duration_s / dt_s  # a float, compared before it is rounded: 1e308 s is inf ticks
    if ticks > MAX_TICKS + 0.5:
        size_GB = duration_s / 1e9 * (400 / dt_s)  # in this order, finite for any finite duration
        raise ConfigError("duration", duration_s, f"at most {MAX_TICKS * dt_s:g} s at a {dt_s:g} s tick ({MAX_TICKS} "
                                                  "ticks: a run keeps every tick's columns in memory, about 400 "
                                                  f"bytes a tick, {size_GB:.3g} GB for this one)")
    n = round(ticks)
    if n < 1:
        raise ConfigError("duration", duration_s, f"at least one tick ({dt_s} s)")
    return n


def hold_collector() -> bool:
    """Hold the garbage collector off for a run's ticks; returns whether it was enabled, for
    :func:`release_collector`. No collection is forced first (a cost to every run, for
    nothing): what exists is frozen, so a collection forced during the ticks stays short."""
    was_enabled = gc.isenabled()
    gc.freeze()
    gc.disable()
    return was_enabled


def release_collector(was_enabled: bool) -> None:
    """Unfreeze what :func:`hold_collector` froze and restore the collector."""
    gc.unfreeze()
    if was_enabled:
        gc.enable()


class RunRecorder(Protocol):
    """What a run needs of a recorder: one call after each tick, one at the end."""

    def tick(self, k: int) -> None: ...

    def finish(self, ticks: int, timing: dict[str, Any] | None = None) -> None: ...


class GuardedRecorder:
    """A recorder whose first failure is kept in :attr:`error` and ends the recording; the run goes on."""

    def __init__(self, recorder: RunRecorder) -> None:
        self._recorder = recorder
        #: Why recording stopped ("" while it goes on).
        self.error = ""

    def tick(self, k: int) -> None:
        """Record tick ``k`` (nothing once recording has failed)."""
        if self.error:
            return
        try:
            self._recorder.tick(k)
        except Exception as error:  # a full disk must not stop the device: note it, go on
            self.error = f"{type(error).__name__}: {error}"

    def finish(self, ticks: int, timing: dict[str, Any] | None = None) -> None:
        """Close the recording after ``ticks`` ticks, with the run's ``timing`` summary (nothing
        once recording has failed)."""
        if self.error:
            return
        try:
            self._recorder.finish(ticks, timing)
        except Exception as error:
            self.error = f"{type(error).__name__}: {error}"

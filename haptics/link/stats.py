"""Link statistics: what happened on a device link, per tick and in total.

A device behind a link (:class:`~haptics.link.host.SerialDevice`) keeps one
:class:`LinkStats`. Per tick it records the tick's :class:`LinkEvent` (``NONE`` for a fresh frame
in sequence), the command-to-feedback latency when a frame acknowledged a new command (the time
from writing a command to reading the first frame of a tick that applied it, us; NaN when none
did) and the frames still waiting behind the one taken. Counters sum up the run; the events'
onsets are kept as ``(tick, kind)``. The loop sends the columns to its recording and the summary
to its ``--json`` object.

A run whose last ``lost_after_ticks`` ticks or more had no fresh frame (a board that went
silent, sent only garbage, stopped answering, or never sent a frame at all) says so: its
summary's ``silent_from_tick`` is the first tick of that stretch (0: no fresh frame in the whole
run), ``None`` otherwise.
"""

from __future__ import annotations

import enum
import math
from typing import Any

import numpy as np

__all__ = ["LINK_COLUMNS", "LinkEvent", "LinkStats"]

#: Per-tick columns (float64 in the loop's result).
LINK_COLUMNS = ("link_event", "link_latency_us", "link_backlog")


class LinkEvent(enum.IntEnum):
    """Why a tick got no fresh sample over the link; 0 is none (a fresh frame in sequence)."""

    NONE = 0
    TIMEOUT = 1
    GAP = 2
    CRC_ERROR = 3
    DISCONNECTED = 4
    WATCHDOG = 5
    BAD_COMMAND = 6
    BEHIND = 7
    CLOCK_STEP = 8

    @property
    def label(self) -> str:
        return self.name.lower().replace("_", " ")


class LinkStats:
    """Per-tick columns and counters of one run over a link (see the module docstring).

    Counters: ``frames`` (STATUS frames taken), ``bytes``, ``crc_errors``, ``discarded_bytes``,
    ``gaps`` (sequence breaks), ``frames_lost`` (sequence numbers missing within a connection),
    ``frames_skipped`` (left unread when the host fell behind), ``timeouts``, ``disconnects``
    (the link went down: a failed port, or a board without a valid frame for too long),
    ``reconnects`` (handshakes that brought it back), ``watchdog`` and ``bad_command`` (frames
    with those board flags), ``clock_steps`` (frames refused for an impossible clock step),
    ``stale_ticks`` (ticks that took no fresh frame: a timeout, a refused frame, the link down).

    Parameters
    ----------
    lost_after_ticks : int
        Ticks without a fresh frame at the end of a run that make it a silent one (>= 1).
    """

    _COUNTERS = ("frames", "bytes", "crc_errors", "discarded_bytes", "gaps", "frames_lost", "frames_skipped",
                 "timeouts", "disconnects", "reconnects", "watchdog", "bad_command", "clock_steps", "stale_ticks")

    def __init__(self, lost_after_ticks: int) -> None:
        self.lost_after_ticks = max(1, lost_after_ticks)
        self.start(0)

    def start(self, n: int) -> None:
        """Zero everything and preallocate ``n`` ticks of columns."""
        for name in self._COUNTERS:
            setattr(self, name, 0)
        self.tick = 0
        self.event = [0] * n
        self.latency_us = [math.nan] * n
        self.backlog = [0] * n
        self.events: list[tuple[int, LinkEvent]] = []
        self._last = LinkEvent.NONE
        self._last_fresh = -1  # the last tick that took a fresh frame
        self._frames_seen = 0

    @property
    def columns(self) -> dict[str, list]:
        """The per-tick columns by name (:data:`LINK_COLUMNS`), filled as the run goes."""
        return dict(zip(LINK_COLUMNS, (self.event, self.latency_us, self.backlog), strict=True))

    def record(self, event: LinkEvent, latency_us: float, backlog: int) -> None:
        """The outcome of the current tick; advances to the next."""
        k = self.tick
        if k < len(self.event):
            self.event[k] = event
            self.latency_us[k] = latency_us
            self.backlog[k] = backlog
        if self.frames != self._frames_seen:  # the tick took a frame
            self._frames_seen = self.frames
            self._last_fresh = k
        else:
            self.stale_ticks += 1
        if event is not LinkEvent.NONE and event is not self._last:
            self.events.append((k, event))
        self._last = event
        self.tick = k + 1

    def summary(self, ticks: int) -> dict[str, Any]:
        """Counters, the lost fraction, latency (median, p99, max) and backlog over ``ticks`` ticks."""
        out: dict[str, Any] = {name: getattr(self, name) for name in self._COUNTERS}
        expected = self.frames + self.frames_lost
        out["lost_pct"] = round(100.0 * self.frames_lost / expected, 4) if expected else 0.0
        latency = np.asarray(self.latency_us[:ticks], dtype=np.float64)
        latency = latency[np.isfinite(latency)]
        out["latency_us"] = ({"median": round(float(np.median(latency)), 1),
                              "p99": round(float(np.percentile(latency, 99)), 1),
                              "max": round(float(latency.max()), 1)} if latency.size else None)
        out["backlog_max"] = max(self.backlog[:ticks], default=0)
        out["events"] = [{"tick": t, "kind": e.label} for t, e in self.events]
        silent_from = min(self._last_fresh, ticks - 1) + 1
        out["silent_from_tick"] = silent_from if ticks - silent_from >= self.lost_after_ticks else None
        return out

"""Time-stamping: speed from the times of the encoder's edges (Merry, van de Molengraft and
Steinbuch, Mechatronics 20(1), 2010).

A capture timer stamps every count change (``Sample.edge_t_s``). An edge event is the pair
(t_e, theta_e), theta_e the boundary crossed: ``c delta`` when the count rose to c, ``(c + 1)
delta`` when it fell to c. A line is fitted by least squares through the last ``events``
events and its slope is the speed:

    w = sum (t_i - t_mean)(theta_i - theta_mean) / sum (t_i - t_mean)^2

(the paper fits a low-order polynomial and evaluates it at the control instant; the first
order, used here, makes that the slope). Without a new edge, the speed cannot exceed one
count over the time since the last edge, ``|w| <= delta / (t - t_e)``: a faster motor would
have made an edge. So a stopping motor's estimate decays as 1/t, the classic bound of
edge-timing methods. A reversal shows as a count falling back; the fit then restarts from
the two latest events.
"""

from __future__ import annotations

from dataclasses import dataclass

from estimation import checks
from estimation.base import Estimator, EstimatorSetup
from estimation.sample import Sample

__all__ = ["TimeStamp", "TimeStampParams"]


@dataclass(frozen=True, kw_only=True)
class TimeStampParams:
    """Tunables of the time-stamping estimator.

    Attributes
    ----------
    events : int
        Edge events fitted (integer from 2 to :data:`~estimation.checks.MAX_WINDOW`).
    """

    events: int = 4

    def __post_init__(self) -> None:
        checks.integer_between("events", self.events, 2, checks.MAX_WINDOW, "events kept, each of them every tick")


class TimeStamp(Estimator):
    """Least-squares slope through the last edge events, bounded by the time since the last."""

    name = "time-stamp"
    Params = TimeStampParams

    def __init__(self, setup: EstimatorSetup, params: TimeStampParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or TimeStampParams()
        self._m = self.params.events
        self._delta = setup.rad_per_count
        self._t = [0.0] * self._m
        self._y = [0.0] * self._m
        self.reset()

    def reset(self) -> None:
        self._n = 0  # events held, up to m
        self._head = 0
        self._started = False
        self._seen_edge = 0.0  # capture time of the newest edge seen
        self._last_counts = 0
        self._direction = 0
        self._slope = 0.0

    def _add(self, t: float, y: float) -> None:
        self._t[self._head] = t
        self._y[self._head] = y
        self._head = (self._head + 1) % self._m
        if self._n < self._m:
            self._n += 1

    def _fit(self) -> float:
        n, m, head = self._n, self._m, self._head
        ts, ys = self._t, self._y
        t_mean = y_mean = 0.0
        for j in range(n):
            i = (head - 1 - j) % m
            t_mean += ts[i]
            y_mean += ys[i]
        t_mean /= n
        y_mean /= n
        num = den = 0.0
        for j in range(n):
            i = (head - 1 - j) % m
            dt = ts[i] - t_mean
            # w = sum (t - t_mean)(theta - theta_mean) / sum (t - t_mean)^2
            num += dt * (ys[i] - y_mean)
            den += dt * dt
        return num / den if den > 0.0 else 0.0

    def update(self, sample: Sample) -> float:
        edge, counts = sample.edge_t_s, sample.counts
        if not self._started:
            # the first sample: where the count is, not an event (its direction is unknown)
            self._started = True
            self._seen_edge = edge
            self._last_counts = counts
            return 0.0
        if edge != self._seen_edge and counts != self._last_counts:
            direction = 1 if counts > self._last_counts else -1
            if direction != self._direction and self._n:
                # a reversal: keep only the newest event before it
                newest = (self._head - 1) % self._m
                last_t, last_y = self._t[newest], self._y[newest]
                self._n = 0
                self._add(last_t, last_y)
            self._direction = direction
            # theta_e = c delta rising, (c + 1) delta falling
            self._add(edge, (counts + (0 if direction > 0 else 1)) * self._delta)
            self._seen_edge = edge
            self._last_counts = counts
            self._slope = self._fit() if self._n >= 2 else 0.0
        if self._n == 0:
            return 0.0
        w = self._slope
        # |w| <= delta / (t - t_e)
        since = sample.t_s - self._seen_edge
        if since > 0.0:
            bound = self._delta / since
            if w > bound:
                return bound
            if w < -bound:
                return -bound
        return w

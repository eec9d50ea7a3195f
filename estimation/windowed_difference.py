"""Windowed encoder difference, as CHAI3D estimates a device's velocity.

CHAI3D keeps a ring buffer of (t, x) and returns ``v = (x_new - x_win) / (t_new - t_win)``
with ``(t_win, x_win)`` the oldest sample inside a window (15 ms for linear, 30 ms for
angular velocity). At a fixed tick that is the sample ``n = round(window_s / dt)`` ticks
back; the denominator uses the recorded sample times, so timing jitter is accounted for.
Until ``n`` samples have passed, the oldest sample seen is used. The estimate is the mean
speed over the window: about ``window_s / 2`` of delay (7.5 ms at the default). Should the
window span no time (repeated time stamps), the last estimate is held rather than divided by
zero.
"""

from __future__ import annotations

from dataclasses import dataclass

from estimation import checks
from estimation.base import Estimator, EstimatorSetup
from estimation.errors import ConfigError
from estimation.sample import Sample

__all__ = ["EncoderWindow", "EncoderWindowParams"]


@dataclass(frozen=True, kw_only=True)
class EncoderWindowParams:
    """Tunables of the windowed difference.

    Attributes
    ----------
    window_s : float
        Window length in seconds; at least one tick.
    """

    window_s: float = 0.015

    def __post_init__(self) -> None:
        checks.positive("window_s", self.window_s)


class EncoderWindow(Estimator):
    """``(x[k] - x[k-n]) / (t[k] - t[k-n])`` over a window of ``n`` ticks."""

    name = "encoder-window"
    Params = EncoderWindowParams

    def __init__(self, setup: EstimatorSetup, params: EncoderWindowParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or EncoderWindowParams()
        ticks = self.params.window_s / setup.dt_s  # compared before it is rounded: 1e308 s is inf ticks
        if ticks > checks.MAX_WINDOW + 0.5:
            raise ConfigError("window_s", self.params.window_s,
                              f"at most {checks.MAX_WINDOW} ticks ({checks.MAX_WINDOW * setup.dt_s:g} s: samples kept "
                              "every tick)")
        self._n = round(ticks)
        if self._n < 1:
            raise ConfigError("window_s", self.params.window_s, f"at least one tick ({setup.dt_s} s)")
        self._scale = setup.rad_per_count
        # ring buffers of the last n + 1 samples
        self._t = [0.0] * (self._n + 1)
        self._c = [0] * (self._n + 1)
        self.reset()

    def reset(self) -> None:
        self._head = 0  # index the next sample is written to
        self._count = 0  # samples seen, saturating at n + 1
        self._last = 0.0

    def update(self, sample: Sample) -> float:
        size = self._n + 1
        head = self._head
        self._t[head] = sample.t_s
        self._c[head] = sample.counts
        self._head = (head + 1) % size
        if self._count < size:
            self._count += 1
        oldest = (head - self._count + 1) % size
        span = sample.t_s - self._t[oldest]
        if span > 0.0:
            # v = (x_new - x_win) / (t_new - t_win)
            self._last = self._scale * (sample.counts - self._c[oldest]) / span
        return self._last

"""Discrete low-pass filters shared by the filtered estimators."""

from __future__ import annotations

import math

from estimation import checks
from estimation.errors import ConfigError

__all__ = ["MIN_CUTOFF_HZ", "LowPass", "check_order"]

#: The lowest cut-off, Hz (a time constant of 160 s): below it a second-order filter's poles are 1
#: within the rounding of a float64 at fast ticks, and the filter drifts.
MIN_CUTOFF_HZ = 1e-3


def check_order(order: object) -> int:
    """``order``, which must be 1 or 2 (a boolean is refused).

    Raises
    ------
    ConfigError
        (key ``order``) otherwise.
    """
    if isinstance(order, bool) or order not in (1, 2):
        raise ConfigError("order", order, "1 or 2")
    return order  # type: ignore[return-value]


class LowPass:
    """First- or second-order discrete low-pass filter with unit DC gain.

    * order 1: the exact (matched-pole) discretisation of ``tau y' + y = x``,
      ``y[k] = y[k-1] + a (x[k] - y[k-1])`` with ``a = 1 - exp(-2 pi fc dt)``.
    * order 2: a Butterworth biquad from the bilinear transform with the cut-off pre-warped
      (:func:`scipy.signal.butter`), ``y[k] = b0 (x[k] + 2 x[k-1] + x[k-2]) - a1 y[k-1] - a2 y[k-2]``:
      its two zeros are at ``z = -1``, so the numerator is ``b0 (1, 2, 1)``. This is the kind of
      filter LabVIEW applies by default.

    Parameters
    ----------
    cutoff_Hz : float
        -3 dB frequency, at least :data:`MIN_CUTOFF_HZ` and strictly below the Nyquist frequency
        ``0.5 / dt_s``, Hz.
    dt_s : float
        Sample period in seconds.
    order : int
        1 or 2.
    """

    def __init__(self, cutoff_Hz: float, dt_s: float, order: int = 1) -> None:
        checks.positive("cutoff_Hz", cutoff_Hz)
        if cutoff_Hz < MIN_CUTOFF_HZ:
            raise ConfigError("cutoff_Hz", cutoff_Hz, f"a frequency of at least {MIN_CUTOFF_HZ:g} Hz (a time constant "
                                                      "of 160 s; a lower second-order filter drifts)")
        if cutoff_Hz >= 0.5 / dt_s:
            raise ConfigError("cutoff_Hz", cutoff_Hz, f"a frequency below Nyquist, {0.5 / dt_s} Hz")
        self.order = check_order(order)
        if order == 1:
            self._a = 1.0 - math.exp(-2.0 * math.pi * cutoff_Hz * dt_s)
        else:
            # b = b0 (1, 2, 1), a = (1, a1, a2)
            # design time only, and only for order 2: scipy.signal costs a second to import
            from scipy.signal import butter

            b, a = butter(2, cutoff_Hz, fs=1.0 / dt_s)
            self._b0 = float(b[0])
            self._a1 = float(a[1])
            self._a2 = float(a[2])
        self.reset()

    def reset(self) -> None:
        """Zero the filter's memory."""
        self._x1 = self._x2 = self._y1 = self._y2 = 0.0

    def step(self, x: float) -> float:
        """Filter one input sample and return the output."""
        if self.order == 1:
            # y[k] = y[k-1] + a (x[k] - y[k-1])
            self._y1 += self._a * (x - self._y1)
            return self._y1
        # y[k] = b0 (x[k] + 2 x[k-1] + x[k-2]) - a1 y[k-1] - a2 y[k-2]
        y = self._b0 * (x + 2.0 * self._x1 + self._x2) - self._a1 * self._y1 - self._a2 * self._y2
        self._x2, self._x1 = self._x1, x
        self._y2, self._y1 = self._y1, y
        return y

"""The paper's method 1: speed from the DC motor's voltage equation.

The armature obeys ``L di/dt + R i = V - K w``, so with the measured current and terminal
voltage the speed is

    w = (V - L di/dt - R i) / K

``di/dt`` is the backward difference of the measured current over one tick,
``(i[k] - i[k-1]) / T``. The Hall sensor's noise enters ``R i / K`` directly (about
R sigma_i / K rad/s rms) and ``L di/dt / K`` amplified by sqrt(2) L / (T K), so the raw
estimate is low-passed (first or second order, :class:`~estimation.filters.LowPass`) at
``cutoff_Hz``; the filter acts on ``w`` as a whole, which for this linear map is the same as
filtering V, i and di/dt alike. ``cutoff_Hz=math.inf`` (TOML ``inf``) gives the raw estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from estimation import checks
from estimation.base import Estimator, EstimatorSetup
from estimation.filters import LowPass, check_order
from estimation.sample import Sample

__all__ = ["CurrentModel", "CurrentModelParams"]


@dataclass(frozen=True, kw_only=True)
class CurrentModelParams:
    """Tunables of the current-model estimators.

    Attributes
    ----------
    cutoff_Hz : float or None
        Cut-off of the low-pass on the speed estimate in Hz; ``math.inf`` (an infinite cut-off
        passes everything; TOML ``inf``) for no filter. ``None`` is taken as ``math.inf``.
    order : int
        Order of that low-pass, 1 or 2.
    """

    cutoff_Hz: float | None = 100.0
    order: int = 1

    def __post_init__(self) -> None:
        if self.cutoff_Hz is None:
            # one spelling of "no filter" inside, so that equal parameters compare equal
            object.__setattr__(self, "cutoff_Hz", math.inf)
        if self.cutoff_Hz != math.inf:
            checks.positive("cutoff_Hz", self.cutoff_Hz)
        check_order(self.order)  # an unfiltered estimate's too: a file's typo is not left silent

    @property
    def filtered(self) -> bool:
        """Whether the estimate is low-passed (a finite cut-off)."""
        return self.cutoff_Hz != math.inf


class CurrentModel(Estimator):
    """Method 1, ``w = (V - L di/dt - R i) / K`` (see the module docstring)."""

    name = "current"
    Params = CurrentModelParams

    def __init__(self, setup: EstimatorSetup, params: CurrentModelParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or CurrentModelParams()
        p = self.params
        self._filter = LowPass(p.cutoff_Hz, setup.dt_s, p.order) if p.filtered else None
        self._R = setup.resistance_ohm
        self._L_over_T = setup.inductance_H / setup.dt_s
        self._inv_K = 1.0 / setup.torque_constant_NmA
        self.reset()

    def reset(self) -> None:
        self._i_prev = 0.0
        self._started = False
        if self._filter is not None:
            self._filter.reset()

    def update(self, sample: Sample) -> float:
        i = sample.current_A
        # L di/dt ~ L (i[k] - i[k-1]) / T, zero on the first sample
        l_didt = self._L_over_T * (i - self._i_prev) if self._started else 0.0
        self._i_prev = i
        self._started = True
        # w = (V - L di/dt - R i) / K
        w = (sample.voltage_V - l_didt - self._R * i) * self._inv_K
        return w if self._filter is None else self._filter.step(w)

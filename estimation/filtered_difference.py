"""Encoder finite difference followed by a first- or second-order low-pass.

This is the filtered velocity a LabVIEW motion board returns from its "Read Velocity"
function in the paper's set-up: the quantisation noise of the finite difference is traded
for the filter's delay (about ``1 / (2 pi fc)`` for the first order).
"""

from __future__ import annotations

from dataclasses import dataclass

from estimation import checks
from estimation.base import Estimator, EstimatorSetup
from estimation.filters import LowPass, check_order
from estimation.finite_difference import EncoderDifference
from estimation.sample import Sample

__all__ = ["EncoderFiltered", "EncoderFilteredParams"]


@dataclass(frozen=True, kw_only=True)
class EncoderFilteredParams:
    """Tunables of the filtered encoder difference.

    Attributes
    ----------
    cutoff_Hz : float
        Cut-off of the low-pass in Hz.
    order : int
        1 (exact first-order pole) or 2 (Butterworth).
    """

    cutoff_Hz: float = 100.0
    order: int = 1

    def __post_init__(self) -> None:
        checks.positive("cutoff_Hz", self.cutoff_Hz)
        check_order(self.order)


class EncoderFiltered(Estimator):
    """``LowPass((x[k] - x[k-1]) / T)``."""

    name = "encoder-filtered"
    Params = EncoderFilteredParams

    def __init__(self, setup: EstimatorSetup, params: EncoderFilteredParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or EncoderFilteredParams()
        self._filter = LowPass(self.params.cutoff_Hz, setup.dt_s, self.params.order)
        self._difference = EncoderDifference(setup)

    def reset(self) -> None:
        self._difference.reset()
        self._filter.reset()

    def update(self, sample: Sample) -> float:
        return self._filter.step(self._difference.update(sample))

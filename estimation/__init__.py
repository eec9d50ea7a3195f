"""Velocity estimators for haptic devices, usable on their own (numpy only).

Each estimator takes one :class:`Sample` per tick (encoder counts, current, voltage) and
returns the motor-shaft speed in rad/s. Build one by name::

    from estimation import EstimatorSetup, make_estimator
    est = make_estimator("current", EstimatorSetup(dt_s=1e-3))
    w = est.update(sample)
"""

from estimation.base import Estimator, EstimatorSetup
from estimation.current_integral import CurrentIntegral
from estimation.current_model import CurrentModel, CurrentModelParams
from estimation.errors import ConfigError, HapticsError
from estimation.filtered_difference import EncoderFiltered, EncoderFilteredParams
from estimation.filters import LowPass
from estimation.finite_difference import EncoderDifference
from estimation.foaw import Foaw, FoawParams
from estimation.fused import Fused, FusedParams
from estimation.kalman import KalmanCA, KalmanCAParams, KalmanCV, KalmanCVParams
from estimation.least_squares import LeastSquares, LeastSquaresParams
from estimation.levant import Levant, LevantParams
from estimation.registry import REGISTRY, estimator_names, make_estimator
from estimation.sample import STATUS_CURRENT_SATURATED, STATUS_VOLTAGE_SATURATED, Sample, SampleBlock
from estimation.time_stamp import TimeStamp, TimeStampParams
from estimation.windowed_difference import EncoderWindow, EncoderWindowParams

__all__ = [
    "REGISTRY",
    "STATUS_CURRENT_SATURATED",
    "STATUS_VOLTAGE_SATURATED",
    "ConfigError",
    "CurrentIntegral",
    "CurrentModel",
    "CurrentModelParams",
    "EncoderDifference",
    "EncoderFiltered",
    "EncoderFilteredParams",
    "EncoderWindow",
    "EncoderWindowParams",
    "Estimator",
    "EstimatorSetup",
    "Foaw",
    "FoawParams",
    "Fused",
    "FusedParams",
    "HapticsError",
    "KalmanCA",
    "KalmanCAParams",
    "KalmanCV",
    "KalmanCVParams",
    "LeastSquares",
    "LeastSquaresParams",
    "Levant",
    "LevantParams",
    "LowPass",
    "Sample",
    "SampleBlock",
    "TimeStamp",
    "TimeStampParams",
    "estimator_names",
    "make_estimator",
]

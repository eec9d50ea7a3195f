"""Estimators by name, so the loop and the command line pick them at run time."""

from __future__ import annotations

from typing import Any

from estimation.base import Estimator, EstimatorSetup
from estimation.current_integral import CurrentIntegral
from estimation.current_model import CurrentModel
from estimation.errors import ConfigError
from estimation.filtered_difference import EncoderFiltered
from estimation.finite_difference import EncoderDifference
from estimation.foaw import Foaw
from estimation.fused import Fused
from estimation.kalman import KalmanCA, KalmanCV
from estimation.least_squares import LeastSquares
from estimation.levant import Levant
from estimation.time_stamp import TimeStamp
from estimation.windowed_difference import EncoderWindow

__all__ = ["REGISTRY", "estimator_names", "make_estimator"]

#: Every registered estimator class by its name.
REGISTRY: dict[str, type[Estimator]] = {
    cls.name: cls
    for cls in (CurrentModel, CurrentIntegral, EncoderDifference, EncoderFiltered, EncoderWindow, Foaw, Levant,
                KalmanCV, KalmanCA, LeastSquares, TimeStamp, Fused)
}


def estimator_names() -> tuple[str, ...]:
    """The registered names, in registration order."""
    return tuple(REGISTRY)


def make_estimator(name: str, setup: EstimatorSetup, params: Any = None) -> Estimator:
    """Build the estimator registered as ``name``.

    Parameters
    ----------
    name:
        A registered name, see :func:`estimator_names`.
    setup:
        Tick and believed motor model.
    params:
        The estimator's own parameter dataclass, or ``None`` for its defaults.

    Raises
    ------
    ConfigError
        If ``name`` is not registered.
    """
    try:
        cls = REGISTRY[name]
    except KeyError:
        raise ConfigError("velocity", name, f"one of {', '.join(REGISTRY)}") from None
    return cls(setup, params)
